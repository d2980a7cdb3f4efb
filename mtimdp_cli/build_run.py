"""Build a config into a run folder: the abstraction, its PRISM files, a geometry check.

What ``mtimdp build`` does, as one library call (the command only parses its options and prints
the summary)::

    from mtimdp_cli import build_run, load_config

    summary = build_run(load_config("configs/double_integrator.yaml"), "runs/di")

The run folder (``abstraction.npz``, ``build.json``, ``config.yaml`` and ``prism/``) appears all
at once: a failed build leaves no partial folder and nothing outside it. A folder that is in the
way and not ours is refused *before* the work (see :func:`mtimdp_cli.output.check_replaceable`).

This module imports nothing heavy at load time (``import mtimdp_cli`` imports it): the
abstraction, numpy and scipy come in when :func:`build_run` runs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import ModelError, MtimdpError, Note

if TYPE_CHECKING:
    from .budget import Budget
    from .config import Config

#: The PRISM files' folder inside a run folder (unless ``prism_dir`` says otherwise).
PRISM_SUBDIR = "prism"
#: PRISM files a build writes by default up to this estimated size (``export_size``); bigger
#: ones are skipped with a note unless asked for (``prism=True``, ``--prism``). README, "Files".
PRISM_DEFAULT_MAX = 2 << 30
#: Free disk space asked for beyond the estimated size (the estimate is within a few per cent).
DISK_MARGIN = 1.1

def build_run(config: Config | str | Path, out: str | Path | None = None, *,
              method: str | None = None, prism: bool | None = None,
              prism_dir: str | Path | None = None,
              verify_geometry: int = 0, force: bool = False, progress: bool = False,
              budget: Budget | str | int | None = None) -> dict:
    """Build the interval MDP abstraction of ``config`` into the run folder ``out``.

    Parameters
    ----------
    config : Config or path
        A validated config (e.g. ``load_config(...).replace(...)``) or a YAML file.
    out : path, optional
        The run folder (default ``runs/<name>-<method>``). An existing folder is replaced only
        if it is a run folder of mtimdp, or empty, or ``force``; else refused before the work.
    method : "stp" | "mtp", optional
        Default: the config's ``method``.
    prism : bool or None
        Also write the PRISM explicit model (``out/prism/``). Its size is estimated first
        (:func:`~mtimdp_cli.solvers.prism_export.export_size`, in the summary as
        ``prism_bytes``). None (default): written up to :data:`PRISM_DEFAULT_MAX` (2 GiB) and
        when it fits the free disk space, else skipped with a note among the ``warnings``;
        True: written whatever its size, refused (``OutputError``, before writing anything)
        when it does not fit the free disk space; False: not written. Only a finite-horizon
        reach-avoid task has build PRISM files; other tasks are exported as their product by
        ``mtimdp solve --backend prism``.
    prism_dir : path, optional
        Write the PRISM folder ``<name>-<method>/`` here instead of ``out/prism/``; files of
        the same names there are replaced only if mtimdp wrote them (or ``force``), checked
        before the work. Written first: a folder that cannot be written leaves no run folder.
    verify_geometry : int
        Re-decide this many enabled and as many random (cell, target) pairs with the slow
        reference geometry (shapely / LP); any disagreement is a :class:`ModelError`.
    force : bool
        Replace what is in the way even if mtimdp did not write it.
    progress : bool
        Progress bars on stderr.
    budget : Budget, size or None
        Memory limit of the build's stages (:class:`~mtimdp_cli.budget.Budget`, or a size such
        as ``"4g"`` / ``"none"``); default a share of the available RAM.

    Returns
    -------
    dict
        The contents of ``build.json`` (the seconds of writing included) and ``out`` (the run
        folder), ``prism`` (the PRISM folder, or None), ``prism_bytes`` (the PRISM files'
        estimated size, or None) and ``geometry_checked_pairs``: what ``mtimdp build --json``
        prints. A skipped PRISM export adds its note to ``warnings``.

    Raises
    ------
    ConfigError, InputError
        A bad config or samples file.
    OutputError
        ``out`` or a file in ``prism_dir`` is in the way (before the work), or cannot be
        written (nothing is left behind), or ``prism=True`` and the PRISM files would not fit
        the free disk space.
    BudgetError
        A stage would not fit the memory limit (refused from the sizes, before allocating).
    ModelError
        The geometry check disagrees with the reference.
    """
    from .abstraction import build_abstraction
    from .budget import Budget
    from .config import Config, load_config
    from .output import check_replaceable, read_json
    from .runs import BUILD_FILE, save_build
    from .solvers.prism_export import check_export_build, export_build, export_size

    if budget is not None and not isinstance(budget, Budget):
        try:
            budget = Budget.of(budget)
        except ValueError as exc:
            raise MtimdpError(f"budget: {exc}") from None
    cfg = config if isinstance(config, Config) else load_config(config)
    # the build's PRISM files state finite-horizon reach-avoid; other tasks are exported as
    # their product by `solve --backend prism`
    asked = prism is True
    prism = prism is not False and cfg.spec.type == "reach_avoid" and cfg.horizon is not None
    skipped = None if prism or not asked else (
        f"no PRISM files: the build's PRISM model states finite-horizon reach-avoid, this task "
        f"is {cfg.spec.type}{' with horizon inf' if cfg.horizon is None else ''}; "
        f"`mtimdp solve DIR --backend prism` exports and solves its product")
    out = Path(out) if out is not None else Path("runs") / f"{cfg.name}-{method or cfg.method}"
    prism_dir = Path(prism_dir) if prism_dir is not None else None
    check_replaceable(out, force)  # before the work, not after it
    if prism and prism_dir is not None:
        check_export_build(prism_dir, cfg.name, method or cfg.method, force)
    ab = build_abstraction(cfg, method, progress=progress, budget=budget)
    if verify_geometry:
        from .geometry_check import verify_sample

        problems = verify_sample(ab, verify_geometry, cfg.seed)
        if problems:
            raise ModelError(f"geometry check: {len(problems)} disagreements with the reference, "
                             f"first: {problems[0]}")
    cells = tuple(int(c) for c in ab.grid.cells)
    size = note = None
    if prism:
        size = export_size(ab.imdp, cells=cells)[0]
        prism, note = _prism_fits(size, prism_dir if prism_dir is not None else out, asked)
    inside = prism and prism_dir is None
    K = cfg.task_horizon.lumped  # the abstraction's steps (lumped steps when system.lump > 1)
    # prism_dir first: a folder that cannot be written then leaves no run folder behind.
    t0 = time.perf_counter()
    exported = None
    if prism and prism_dir is not None:
        exported = export_build(ab.imdp, cfg.name, ab.method, K, root=prism_dir, cells=cells,
                                force=force, progress=progress)
    save_build(ab, out, force=force, extra=(lambda tmp: export_build(
        ab.imdp, cfg.name, ab.method, K, folder=tmp / PRISM_SUBDIR, cells=cells,
        progress=progress)) if inside else None,
        seconds={"export": time.perf_counter() - t0} if exported else None)
    prism_folder = exported.folder if exported else out / PRISM_SUBDIR if prism else None
    s = read_json(out / BUILD_FILE)  # the summary with the seconds of writing it
    note = note or skipped
    if note:
        s["warnings"] = [*s.get("warnings", []), Note(note)]
    return {**s, "out": str(out), "prism": str(prism_folder) if prism_folder else None,
            "prism_bytes": size, "geometry_checked_pairs": 2 * verify_geometry}


def free_space(path: Path) -> int:
    """Free bytes of the file system that holds ``path`` (its nearest existing folder)."""
    import shutil

    for p in (path, *path.absolute().parents):
        if p.is_dir():
            return shutil.disk_usage(p).free
    return shutil.disk_usage(".").free


def _prism_fits(size: int, where: Path, asked: bool) -> tuple[bool, str | None]:
    """Whether the build writes its PRISM files of ``size`` bytes (estimated) into ``where``,
    and the note of a skip. Not fitting the free space: refused if ``asked``, else skipped;
    over :data:`PRISM_DEFAULT_MAX`: skipped unless ``asked``."""
    from .budget import human
    from .errors import option
    from .output import OutputError, short_path

    free = free_space(Path(where))
    if size * DISK_MARGIN > free:
        if asked:
            raise OutputError(short_path(where), f"the PRISM files need about {human(size)}, "
                              f"more than the {human(free)} free there: free some space, write "
                              f"them to {option('prism_elsewhere')}, or {option('no_prism')}")
        return False, (f"PRISM files not written: about {human(size)}, more than the "
                       f"{human(free)} free on {short_path(where)}")
    if size > PRISM_DEFAULT_MAX and not asked:
        return False, (f"PRISM files not written: about {human(size)}, over the "
                       f"{human(PRISM_DEFAULT_MAX)} a build writes by default; "
                       f"{option('write_prism')} writes them")
    return True, None
