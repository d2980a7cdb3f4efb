"""The tolerance of the cover decision, shared by the decision (:mod:`cover`), its LP and
shapely cross-checks (:mod:`geometry_check`) and the controller.

A cell counts as covered when the cell shrunk by ``SHRINK`` (1e-9) of its width on every side is
covered; comparisons use a numerical zero of ``NUM_TOL`` (1e-12) relative to the coordinates'
scale (:func:`cover.numerical_zero`).
"""

from __future__ import annotations

SHRINK = 1e-9
NUM_TOL = 1e-12
