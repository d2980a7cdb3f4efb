"""Process settings of the ``mtimdp`` command, made before numpy is imported.

numpy advises the kernel to back every array over 4 MB with transparent huge pages. Where the
kernel's THP ``defrag`` setting is ``madvise`` (a common default), a first touch of such memory
then waits for synchronous memory compaction whenever no huge page is free (numpy issue
#31590). On the benchmark machine the 200x200 build took 17.0-23.2 s without the advice against
21.5-29.3 s with it (three runs; system time 5.9 s against 9.8 s in one), while saving and
loading its 1 GB file were faster with it in those runs (benchmarks/README.md, "Huge pages").
The build dominates, so the command turns the advice off, unless the user set
``NUMPY_MADVISE_HUGEPAGE`` (``=1`` restores numpy's default). The library itself changes
nothing: programs importing it keep their own numpy settings.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
