"""Process settings of the ``mtimdp`` command, made before numpy is imported.

numpy advises the kernel to back every array over 4 MB with transparent huge pages. Where the
kernel's THP ``defrag`` setting is ``madvise`` (a common default), a first touch of such memory
then waits for synchronous memory compaction whenever no huge page is free (numpy issue
#31590). On the benchmark machine that made every fresh large array several times slower to
fill: reading the 1 GB ``abstraction.npz`` of a 200x200 build took 3.0 s instead of 0.95 s, the
build itself ~20 % longer (benchmarks/README.md, "Huge pages"). The command therefore turns the
advice off, unless the user set ``NUMPY_MADVISE_HUGEPAGE`` (``=1`` restores numpy's default).
The library itself changes nothing: programs importing it keep their own numpy settings.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
