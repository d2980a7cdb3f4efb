"""Solvers of interval MDPs: bundled value iteration, PRISM and Storm.

Names the CLI shows in its options live here, in a module that imports nothing heavy.
"""

#: Solver backends of ``mtimdp solve`` / ``run`` / ``batch``.
BACKENDS = ("bundled", "prism", "storm")
#: Default folder of exported PRISM models, relative to the current directory.
EXPORT_ROOT = "prism_models"
