"""mtimdp: data-driven interval MDP abstractions and certified reach-avoid controllers.

The library knows nothing of the command line; ``mtimdp_cli.cli`` is a thin layer over it.
What a Python user needs is here, imported when first used (so that ``import mtimdp_cli`` and
``mtimdp --version`` load neither numpy nor scipy)::

    import mtimdp_cli as mt

    cfg = mt.load_config("configs/double_integrator.yaml")
    mt.build_run(cfg, "runs/di")                     # what `mtimdp build` does
    mt.solve_run("runs/di")                          # what `mtimdp solve` does
    run = mt.load_run("runs/di")
    sol = mt.solve(mt.run_problem(run))              # the one engine, every task

Configs: :func:`load_config`, :func:`parse_config`, :class:`Config`. Building:
:func:`build_abstraction` (-> :class:`Abstraction`), :func:`save_build`, :func:`build_run`,
:func:`load_run`. Whole stages on run folders: :func:`run_config`, :func:`solve_run`,
:func:`simulate_run`, :func:`run_problem`. The engine: :class:`Problem`,
:func:`config_problem`, :func:`solve`, :class:`Horizon`, :func:`reach_avoid_product`,
:func:`safety_product`. Controllers: :func:`build_controller`, :class:`Controller`,
:func:`simulate`, :func:`noise_source`. Models and files: :class:`IMDP`, :func:`from_entries`,
:func:`read_prism`, :func:`export_prism`, :func:`export_drn`. Model files and properties:
:func:`read_model` (PRISM explicit, Storm DRN), :func:`parse_property`,
:func:`read_properties`, :func:`property_problem` (a property as a :class:`Problem`),
:func:`solve_file` (what ``mtimdp solve FILE --property`` does). Errors:
:class:`MtimdpError` and its subclasses.
"""

from __future__ import annotations

import importlib
from typing import Any

# Light modules: imported now. ``build_run`` is also the name of its module, and importing a
# submodule sets the package attribute of its name: imported here, the function wins.
from .build_run import build_run
from .errors import BackendError, ConfigError, InputError, ModelError, MtimdpError

__version__ = "0.1.0"

#: Name -> module of every lazily exported object.
_LAZY = {
    "load_config": "config", "parse_config": "config", "Config": "config",
    "build_abstraction": "abstraction", "Abstraction": "abstraction",
    "save_build": "runs", "load_run": "runs", "Run": "runs",
    "run_config": "pipeline", "solve_run": "pipeline", "simulate_run": "pipeline",
    "run_problem": "pipeline",
    "Problem": "spec.solve", "config_problem": "spec.solve", "solve": "spec.solve",
    "SpecSolution": "spec.solve",
    "Horizon": "horizon",
    "reach_avoid_product": "spec.product", "safety_product": "spec.product",
    "Controller": "controller",
    "build_controller": "refinement",
    "simulate": "simulation", "noise_source": "simulation",
    "IMDP": "imdp", "from_entries": "imdp",
    "read_prism": "solvers.prism_read",
    "export_prism": "solvers.prism_export",
    "export_drn": "solvers.storm",
    "read_model": "solvers.foreign", "parse_property": "spec.pctl",
    "read_properties": "spec.pctl", "property_problem": "model_files", "solve_file": "model_files",
    "OutputError": "output",
    "BudgetError": "budget",
}

#: Where each exported name lives (the eager ones included).
MODULES = {**_LAZY, "build_run": "build_run", "MtimdpError": "errors", "ConfigError": "errors",
           "InputError": "errors", "ModelError": "errors", "BackendError": "errors"}

__all__ = [
    # configs
    "load_config", "parse_config", "Config",
    # building
    "build_abstraction", "Abstraction", "save_build", "build_run", "load_run", "Run",
    # whole stages on run folders
    "run_config", "solve_run", "simulate_run", "run_problem",
    # the engine
    "Problem", "config_problem", "solve", "SpecSolution", "Horizon", "reach_avoid_product",
    "safety_product",
    # controllers and the closed loop
    "Controller", "build_controller", "simulate", "noise_source",
    # models and files
    "IMDP", "from_entries", "read_prism", "export_prism", "export_drn",
    # model files and PRISM properties
    "read_model", "parse_property", "read_properties", "property_problem", "solve_file",
    # errors
    "MtimdpError", "ConfigError", "InputError", "ModelError", "BackendError", "OutputError",
    "BudgetError",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
