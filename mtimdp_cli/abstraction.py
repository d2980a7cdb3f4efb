"""The pipeline from a config to an interval MDP: partition -> labels -> target sets -> enabled
actions -> PAC intervals -> iMDP (with per-sub-region rows for multiple-target models)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .arrays import distance_to_boxes, ranges
from .budget import Budget, check_build, check_rows
from .config import Config, pilot_size
from .config_model import grid_of, system_of
from .enabled_actions import EnabledActions, enabled_actions, keep_nearest
from .errors import ConfigError, InputError, Text
from .every_step import failure_bounds, intermediate_boxes, partial_sums, with_failures
from .imdp import IMDP
from .intervals import OffsetCounts, ReferenceRows, offset_counts, reference_rows, robust_rows
from .lumping import lumped_samples
from .noise import step_samples
from .nonlinear import residual_boxes
from .paper_mode import alpha_enabled_pairs, both_cells_subregions, dynabs_transitions, floor_lower
from .partition import Grid, Labels, label_cells
from .system import LinearSystem
from .target_boxes import target_box_actions
from .target_sets import TargetSets
from .timing import Stages
from .uncertainty import MeanGroups, exact_groups, group_boxes, mean_boxes

STAGES = ["noise", "partition", "target_sets", "actions", "intervals", "imdp"]
#: Farthest a successor mean may lie from its reference point, in cells (farther: an overflow,
#: or a spread whose window of offsets no memory holds).
MAX_MEAN_SPREAD = 1e6
#: A build whose ``alpha_union`` exceeds this is warned about (a confidence below 95 %), with
#: the ``confidence.beta`` that brings it to this level (``suggested_beta``).
ALPHA_WARN = 0.05


def beta_for(alpha: float, events: int) -> float:
    """The largest beta of two significant digits with ``beta * events <= alpha``."""
    x = alpha / events
    unit = 10.0 ** (math.floor(math.log10(x)) - 1)
    beta = float(f"{math.floor(x / unit * (1 + 1e-12)) * unit:.2g}")
    while beta * events > alpha:  # floating-point rounding of the digits
        beta = float(f"{beta - unit:.2g}")
    return beta


@dataclass(frozen=True, eq=False)
class Abstraction:
    """Everything a build produces; ``imdp`` is what the solvers need.

    Rows ``0 .. len(rows.refs)-1`` of the iMDP's row pool are the reference-point rows (the
    sub-region rows), the rest are interval hulls of multiple-target choices.
    """

    config: Config
    method: str
    grid: Grid
    system: LinearSystem
    labels: Labels
    targets: TargetSets
    actions: EnabledActions
    counts: OffsetCounts
    rows: ReferenceRows
    imdp: IMDP
    timings: dict = field(default_factory=dict)
    step_samples: int = 0  # per-step noise samples consumed (lump T: T per lumped sample)
    means: MeanGroups | None = None  # mean-set boxes of the sub-regions (module uncertainty)

    @property
    def L_max(self) -> int:
        return int(self.actions.L.max(initial=0))

    @property
    def alpha_paper(self) -> float:
        """Theorem 2 of the paper: ``beta * N * M * L_max`` (capped at 1)."""
        c = self.config
        return min(1.0, c.beta * self.grid.n_cells * self.targets.count * max(self.L_max, 1))

    @property
    def alpha_union(self) -> float:
        """Union bound over the distinct events actually used (capped at 1)."""
        return min(1.0, self.config.beta * self.rows.events)

    @property
    def vacuous(self) -> bool:
        """The confidence ``1 - alpha_union`` is 0 (``alpha_union`` is capped at 1): the bounds
        certify nothing."""
        return self.alpha_union >= 1.0

    @property
    def suggested_beta(self) -> float | None:
        """The ``confidence.beta`` that gives ``alpha_union <= ALPHA_WARN`` on these events
        (two significant digits, rounded down), when the config's gives more; else None."""
        if self.alpha_union <= ALPHA_WARN or not self.rows.events:
            return None
        return beta_for(ALPHA_WARN, self.rows.events)

    def confidence_text(self) -> str:
        """``alpha_union = ...`` with how it arises (the warnings' and the guarantee's words)."""
        c, e = self.config, self.rows.events
        if self.vacuous:
            return f"alpha_union = min(1, beta {c.beta:g} x {e} events) = 1"
        return f"alpha_union = beta {c.beta:g} x {e} events = {self.alpha_union:.2g}"

    def confidence_fix(self) -> str:
        b = self.suggested_beta
        return f"confidence.beta {b:g} gives alpha_union {b * self.rows.events:.2g}"

    def confidence_remedy(self) -> str:
        b = self.suggested_beta
        return f"set confidence.beta to {b:g} (alpha_union {b * self.rows.events:.2g})"

    @property
    def guarantee(self) -> str:
        notes = []
        if self.vacuous:
            notes.append(f"vacuous: {self.confidence_text()}, confidence 1 - alpha = 0 "
                         f"({self.confidence_fix()})")
        if self.config.unseen == "drop":
            notes.append("unseen: drop (the paper's rule) — NOT covered by the PAC guarantee")
        if self.config.goal_rule == "overlap" and self.labels.goal_partial:
            notes.append("goal labelling 'overlap' — optimistic for the true goal set")
        if self.config.paper.active:
            notes.append(self.config.paper.note())
        return "; ".join(notes) if notes else "covered"

    @property
    def transitions_reported(self) -> int:
        """Transitions as the config's ``paper.count`` counts them (default: the model's)."""
        if self.config.paper.count == "dynabs":
            return dynabs_transitions(self.imdp.n_transitions, self.grid.n_cells,
                                      self.labels.goal, self.actions.choice_state)
        return self.imdp.n_transitions

    @property
    def alpha_reported(self) -> float:
        """The confidence the config's ``paper.alpha`` reports (default: ``alpha_paper``)."""
        if self.config.paper.alpha == "enabled_pairs":
            return alpha_enabled_pairs(self.config.beta, self.grid.n_cells,
                                       self.actions.n_choices)
        return self.alpha_paper

    def paper_summary(self) -> dict:
        """The ``paper`` block of build.json (only for builds in paper mode)."""
        return {"settings": self.config.paper.to_dict(), "transitions": self.transitions_reported,
                "alpha": self.alpha_reported, "note": self.config.paper.note()}

    def warnings(self) -> list[str]:
        out = self.labels.warnings()
        if self.vacuous:
            out.append(f"confidence is vacuous: {self.confidence_text()}, so the bounds hold "
                       f"with confidence 1 - alpha = 0 and certify nothing; "
                       f"{self.confidence_remedy()}")
        elif self.alpha_union > ALPHA_WARN:
            out.append(f"confidence is weak: {self.confidence_text()} > {ALPHA_WARN}: the "
                       f"bounds hold with confidence only {1 - self.alpha_union:.2g}; "
                       f"{self.confidence_remedy()}")
        if not self.actions.n_choices:
            out.append(no_action_reason(self))
        wide = self.mean_set_summary().get("widest_box_cells")
        # (target boxes are wider than a cell by design: module target_boxes)
        if wide and max(wide) >= 1 and self.config.target_size is None:
            names = self.axis_names()
            axes = ", ".join(f"{names[k]} ({w:.3g})" for k, w in enumerate(wide) if w >= 1)
            out.append(f"the successor means are known only to a box up to a cell wide or more "
                       f"along {axes} (system.models, q_uncertain, the drift's enclosure): no "
                       f"sample lands in one cell for every mean, so those lower bounds are 0; "
                       f"coarser cells along those axes or a smaller model set tighten them")
        return out

    def axis_names(self) -> list[str]:
        c = self.config
        return list(c.state_names) if c.state_names else [f"x{k + 1}" for k in
                                                           range(self.grid.ndim)]

    def mean_set_summary(self) -> dict:
        """build.json's ``mean_sets`` block (empty without a model set)."""
        c, g = self.config, self.means
        if g is None or g.exact:
            return {}
        out: dict = {"groups": g.count, "quantum": f"1/{g.quantum} cell",
                     "widest_box_cells": (g.hi - g.lo).max(axis=0).tolist() if g.count else []}
        covers = []
        if c.target_size is not None:
            out["target_size"] = c.target_size.tolist()
            covers.append("every nominal mean in the action's target box")
        ms = c.models
        if ms is not None:
            out.update({"vertex_models": ms.n_vertices, "sequences": ms.n_vertices ** c.lump,
                        "eta_lower": ms.eta_lower.tolist(), "eta_upper": ms.eta_upper.tolist()})
            covers.append(f"every model in the convex hull of the {ms.n_vertices} vertex models, "
                          "the additive term anywhere in its box at every step")
        out["covers"] = "; ".join(covers)
        return out

    def summary(self) -> dict:
        """The contents of build.json."""
        c, oc = self.config, self.counts
        return {
            "name": c.name,
            "config": c.source,
            "method": self.method,
            "dimension": self.grid.ndim,
            "cells": self.grid.n_cells,
            "cells_per_axis": list(self.grid.cells),
            "states": self.imdp.n_states,
            "sink_state": self.grid.sink,
            "goal_cells": int(self.labels.goal.sum()),
            "unsafe_cells": int(self.labels.unsafe.sum()),
            "goal_rule": c.goal_rule,
            "target_sets": self.targets.count,
            "target_shapes": [list(s) for s in self.targets.shapes],
            "target_lattice": self.targets.stride.tolist(),
            "candidate_pairs": self.actions.candidates,
            "state_actions": self.actions.n_choices,
            "cells_with_actions": int(len(np.unique(self.actions.choice_state))),
            "L_max": self.L_max,
            "transitions": self.imdp.n_transitions,
            "distinct_rows": self.imdp.n_rows,
            "unseen": c.unseen,
            "window": oc.window.tolist(),
            "samples": oc.Z,
            "samples_per_step": self.step_samples,
            "samples_lumped": oc.Z + oc.pilot,
            "pilot_samples": oc.pilot,
            "samples_outside_window": oc.outside_window,
            "beta": c.beta,
            "alpha_paper": self.alpha_paper,
            "alpha_union": self.alpha_union,
            "events": self.rows.events,
            **({"suggested_beta": self.suggested_beta} if self.suggested_beta else {}),
            "guarantee": self.guarantee,
            **({"paper": self.paper_summary()} if c.paper.active else {}),
            "horizon": c.task_horizon.json(),
            "horizon_steps": c.task_horizon.fields()["horizon_steps"],
            "horizon_lumped": c.task_horizon.json(),
            "lump": c.lump,
            **({"every_step": True} if c.spec.every_step and c.lump > 1 else {}),
            "input_matrix": "square" if self.system.square else "wide",
            **({"mean_sets": self.mean_set_summary()} if self.mean_set_summary() else {}),
            "warnings": self.warnings(),
            "timings": self.timings,
        }


def build_abstraction(config: Config, method: str | None = None,
                      samples: np.ndarray | None = None, progress: bool = False,
                      budget: Budget | None = None) -> Abstraction:
    """Build the STP or MTP interval MDP of a config.

    Parameters
    ----------
    config : Config
    method : "stp" or "mtp"; default ``config.method``.
    samples : (Z, n) per-step noise samples; default: the config's noise source. With
        ``lump`` T > 1 they are grouped into ``floor(Z / T)`` lumped samples (module lumping).
    progress : show a progress bar.
    budget : memory limit, checked from the sizes before each big stage (default: a share of
        the available RAM, :meth:`Budget.default`); raises :class:`~mtimdp_cli.budget.BudgetError`.
    """
    method = method or config.method
    if config.target_size is not None and method != "stp":
        raise ConfigError("method", "stp for a config with system.target_size (each action "
                          "aims at one cell's box)", method, source=config.source)
    budget = Budget.default() if budget is None else budget
    file_size = None
    if samples is None and config.noise.samples_file is not None:
        from .files import regular_file

        file_size = regular_file(config.noise.samples_file, "noise samples file")
    check_build(config, method, budget, file_size)
    st = Stages(STAGES, progress=progress, desc=f"build {method}")
    with st.stage("noise"):
        if samples is None:
            samples = step_samples(config.noise, config.ndim, config.lump)
        n_step = len(samples)
        per_step = samples
        samples = lumped_samples(samples, config.A, config.lump)
        # unseen.pilot, or by default a share of the samples (config.pilot_size)
        pilot = pilot_size(len(samples)) if config.pilot is None else config.pilot
        if config.unseen == "window" and config.window is None and \
                pilot >= len(samples) and config.noise.samples_file is not None:
            raise InputError(config.noise.samples_file, f"{n_step} samples give {len(samples)} "
                             f"(lumped, system.lump = {config.lump}) samples, not more than "
                             f"unseen.pilot = {pilot}: none would be left to count")
        if config.unseen == "window" and config.window is None and pilot < 1:
            raise InputError(config.noise.samples_file or config.source, f"{n_step} samples "
                             f"give {len(samples)} (lumped, system.lump = {config.lump}): the "
                             "default unseen.pilot needs at least 2 to choose the window from "
                             "and count the rest; give more samples or an unseen.window")
    with st.stage("partition"):
        grid = grid_of(config)
        system = system_of(config)
        labels = label_cells(grid, config.goal, config.unsafe, config.goal_rule)
    with st.stage("target_sets"):
        targets = TargetSets.for_method(grid, method, config.target_shapes, config.singletons,
                                        config.lattice)
    with st.stage("actions"):
        active = ~(labels.goal | labels.unsafe)
        if config.target_size is None:
            actions = enabled_actions(grid, system, targets, active)
        else:
            actions = target_box_actions(grid, system, config.target_size, active, budget,
                                         f"{config.source}: ")
        if config.max_per_cell is not None:
            actions = keep_nearest(actions, goal_distance(grid, targets, actions, config.goal),
                                   config.max_per_cell)
        paper = config.paper
        # The model's sub-regions; ``actions`` keeps the c* rule's (what the controller does).
        model_actions = both_cells_subregions(actions, targets) \
            if paper.mtp_rows == "both" and method == "mtp" else actions
    with st.stage("intervals"):
        oc, means, rows, sub_row = interval_rows(config, grid, system, labels, model_actions,
                                                 samples, per_step, pilot, budget)
    with st.stage("imdp"):
        # A floored hull no longer contains its sub-region rows (that is its unsoundness), so
        # the model keeps only the hull then.
        imdp = assemble_imdp(grid, labels, model_actions, rows,
                             keep_subregions=(method == "mtp") and paper.sound,
                             absent_lower=None if paper.lower_floor > 0 else 0.0,
                             sub_row=sub_row)
    timings = st.close()
    return Abstraction(config=config, method=method, grid=grid, system=system, labels=labels,
                       targets=targets, actions=actions, counts=oc, rows=rows, imdp=imdp,
                       timings=timings, step_samples=n_step, means=means)


def interval_rows(config: Config, grid: Grid, system: LinearSystem, labels: Labels,
                  actions: EnabledActions, samples: np.ndarray, per_step: np.ndarray,
                  pilot: int, budget: Budget
                  ) -> tuple[OffsetCounts, MeanGroups, ReferenceRows, np.ndarray]:
    """The PAC rows of the sub-regions: the noise window's counts, the mean-set groups, the
    rows and each sub-region's row (module intervals; with a set of means, robust rows; with
    ``spec.every_step``, the intermediate failures moved to the sink)."""
    boxes = sub_region_boxes(config, grid, system, actions)
    # the noise window; a mean set shifts it per box (intervals.robust_rows)
    oc = offset_counts(samples, grid, config.unseen, config.window, pilot, config.margin)
    where = f"{config.source}: "
    if boxes is None:
        means = exact_groups(len(actions.sub_refs), grid.ndim)
        refs = np.unique(actions.sub_refs)
        check_rows(len(refs), oc.counts.size, grid.ndim, budget, where)
        rows = reference_rows(grid, oc, refs, config.beta)
    else:
        # a row of a box's group lists the noise window widened by the box (at most this)
        per_row = int(np.prod(oc.window[:, 1] - oc.window[:, 0] + 3 + np.ceil(
            (boxes[1] - boxes[0]).max(axis=0, initial=0) / grid.width).astype(int)))
        means = group_boxes(*boxes, grid.width, refs=actions.sub_refs,
                            max_pairs=row_limit(budget, per_row, grid.ndim))
        keys = np.unique(actions.sub_refs * means.count + means.of)
        check_rows(len(keys), per_row, grid.ndim, budget, where)
        rows = robust_rows(grid, oc, samples[oc.pilot:], keys // means.count,
                           keys % means.count, means.lo, means.hi, config.beta)
    if config.paper.lower_floor > 0:
        rows = replace(rows, lo=floor_lower(rows.lo, rows.hi, config.paper.lower_floor))
    sub_row = rows.row_of(actions.sub_refs, None if boxes is None else means.of)
    if config.spec.every_step and config.lump > 1:
        rows, sub_row = every_step_rows(config, grid, system, labels, actions, rows, sub_row,
                                        per_step, oc)
    return oc, means, rows, sub_row


def every_step_rows(config: Config, grid: Grid, system: LinearSystem, labels: Labels,
                    actions: EnabledActions, rows: ReferenceRows, sub_row: np.ndarray,
                    per_step: np.ndarray, oc: OffsetCounts) -> tuple[ReferenceRows, np.ndarray]:
    """Rows whose sink also holds the bound of an intermediate failure (module every_step)."""
    cells = np.repeat(actions.choice_state, actions.L)
    lo, hi = intermediate_boxes(grid, config.A, config.B, config.q, system, cells,
                                actions.sub_refs)
    W = partial_sums(per_step, config.A, config.lump)[oc.pilot:]
    cap = int(np.abs(oc.window).max()) + 1
    fail, events = failure_bounds(grid, labels.unsafe, lo, hi, W, cap, config.beta)
    return with_failures(rows, sub_row, fail, events)


def row_limit(budget: Budget, offsets: int, n: int) -> int | None:
    """Most (reference cell, mean box) rows that fit half the memory limit
    (:func:`budget.check_rows`'s bytes per entry), or None without a limit."""
    if budget.memory is None:
        return None
    return max(1, int(budget.memory / 2 / (offsets * (8 * n + 51))))


def sub_region_boxes(config: Config, grid: Grid, system: LinearSystem,
                     actions: EnabledActions) -> tuple[np.ndarray, np.ndarray] | None:
    """The mean-set box of every sub-region, (sum L, n) lower and upper ends of ``m - c`` in
    state units, or None: every mean is its reference point."""
    if config.models is None and config.target_size is None and config.drift is None:
        return None
    cells = np.repeat(actions.choice_state, actions.L)
    half = None if config.target_size is None else config.target_size / 2
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below
        lo, hi = mean_boxes(grid, system, config.models, config.lump, cells, actions.sub_refs,
                            half)
        if config.drift is not None:  # the part of f the linear feedback leaves: per cell
            used, inverse = np.unique(cells, return_inverse=True)
            low = grid.lower + grid.multi_index(used) * grid.width
            r_lo, r_hi = cell_residuals(config, low, low + grid.width)
            lo, hi = lo + r_lo[inverse.ravel()], hi + r_hi[inverse.ravel()]
    # Overflow, or a spread no window of offsets could list: refused before any counting
    spread = np.maximum(np.abs(lo), np.abs(hi)) / grid.width
    bad = ~np.all(spread <= MAX_MEAN_SPREAD, axis=1)  # NaN and inf included
    if bad.any():
        first = int(np.argmax(bad))
        cell, far = int(cells[first]), float(np.nan_to_num(spread[first].max(), nan=np.inf))
        key = "system.f" if config.drift is not None else \
            "system.models" if config.models is not None else "system.target_size"
        raise ConfigError(key, f"successor means within {MAX_MEAN_SPREAD:g} cells of the "
                          "reference point on every cell",
                          Text(f"{far:.3g} cells on cell {cell} (centre "
                               f"{grid.centres(np.array([cell]))[0].tolist()})"),
                          source=config.source)
    return lo, hi


def cell_residuals(config: Config, low: np.ndarray, high: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of ``f(x) - A x`` over cells (module nonlinear); a drift undefined somewhere
    on a cell (log of a negative number, a division by 0) is refused naming the cell."""
    try:
        return residual_boxes(config.drift, config.A, low, high)
    except (ValueError, ZeroDivisionError) as exc:
        raise ConfigError("system.f", "a drift defined on every cell of the domain",
                          Text(str(exc)), source=config.source) from None


def pilot_text(summary: dict) -> str | None:
    """The summary line of a build whose window a pilot split chose (None without one)."""
    if not summary.get("pilot_samples"):
        return None
    return (f"samples: {summary['pilot_samples']} of {summary['samples_lumped']} set aside as "
            f"the pilot that chose the offset window (unseen.pilot), {summary['samples']} "
            f"counted by the PAC intervals")


def no_action_reason(ab: Abstraction) -> str:
    """The warning of a build without any enabled action: why, and what to change.

    A cell Q can only be steered onto one reference point if, along every state axis, the
    spread of its image ``A Q`` (``|A| w``, w the cell widths) is no more than the reach of the
    inputs ``B U`` (``|B| (u_upper - u_lower)``); the axes where it is not are named. Else no
    Pre set of a target set (or union of them) covers a whole cell, for another reason (the
    reference points the inputs reach are goal, unsafe or outside the domain).
    """
    c, grid, system = ab.config, ab.grid, ab.system
    n = ab.actions.candidates
    head = "no state-action is enabled" + (f" (0 of {n} candidate (cell, target set) pairs)"
                                           if n else "")
    active = ~(ab.labels.goal | ab.labels.unsafe)
    if not active.any():
        return f"{head}; every cell is goal or unsafe, no cell has an action to choose"
    names = ab.axis_names()
    if c.target_size is not None:
        return _no_target_box_reason(ab, head, names)
    spread = np.abs(system.A) @ grid.width
    reach = np.abs(system.B) @ (system.u_upper - system.u_lower)
    short = np.flatnonzero(spread > reach * (1 + 1e-9))
    lumped = f" (the {c.lump}-step A and B)" if c.lump > 1 else ""
    # STP: a target set's union of Pre sets (MTP) may cover a cell that no single one does
    mtp = " or method mtp" if ab.method == "stp" else ""
    if len(short):
        axes = " and ".join(f"{names[k]} ({spread[k]:.3g} > {reach[k]:.3g})" for k in short)
        return (f"{head}; a cell's image A Q spreads wider than the inputs B U reach{lumped} "
                f"along {axes}, so no input steers a whole cell onto one reference point: "
                f"widen inputs.lower/upper, use smaller cells along "
                f"{', '.join(names[k] for k in short)} (more partition.cells), more steps per "
                f"abstraction step (system.lump){mtp}")
    return (f"{head}; no cell lies wholly in the Pre set of a target set (the states the inputs "
            f"steer onto its reference point){lumped}: widen inputs.lower/upper, change "
            f"partition.cells{mtp}, or check the domain, drift and goal and unsafe sets")


def _no_target_box_reason(ab: Abstraction, head: str, names: list[str]) -> str:
    """Target boxes: along an axis the input does not move, every vertex of a cell lands
    within the cell's spread ``|A| width``, and a box must hold that spread plus one cell to
    contain a target cell's centre for sure."""
    system, grid, size = ab.system, ab.grid, ab.config.target_size
    still = np.flatnonzero(system.B[:, 0] == 0)
    need = np.abs(system.A) @ grid.width + grid.width
    short = [k for k in still if size[k] < need[k]]
    if short:
        axes = " and ".join(f"{names[k]} ({size[k]:.3g} < {need[k]:.3g})" for k in short)
        return (f"{head}; along {axes} the input does not move the state, and system.target_size "
                f"is below a cell's spread |A| width plus one cell, so no target centre is "
                f"reachable from every vertex of a cell: widen system.target_size there")
    return (f"{head}; no cell reaches a target box from all its vertices within the inputs: "
            f"widen system.target_size or inputs.lower/upper, or change partition.cells")


def goal_distance(grid: Grid, targets: TargetSets, actions: EnabledActions,
                  goal: np.ndarray) -> np.ndarray:
    """(C,) distance from the centroid of each choice's target set to the goal set."""
    tids, inverse = np.unique(actions.choice_action, return_inverse=True)
    members = targets.members(tids)
    centres = grid.centres(np.where(members >= 0, members, 0))
    valid = (members >= 0)[..., None]
    centroid = (centres * valid).sum(axis=1) / valid.sum(axis=1)
    return distance_to_boxes(centroid, goal)[inverse.ravel()]


def assemble_imdp(grid: Grid, labels: Labels, actions: EnabledActions, rows: ReferenceRows,
                  keep_subregions: bool, absent_lower: float | None = 0.0,
                  sub_row: np.ndarray | None = None) -> IMDP:
    """Pool the reference rows and the interval hulls of multi-region choices into one iMDP.

    ``sub_row`` (sum L,): the row of each sub-region; default the row of its reference cell.

    ``absent_lower`` is the hull's lower bound of a successor that some sub-region row does not
    list: 0 (sound), or ``None`` for the least lower bound of the rows that list it (the
    paper's reading, see :mod:`paper_mode`; NOT sound).
    """
    S = grid.n_cells + 1
    ref_row = rows.row_of(actions.sub_refs) if sub_row is None else sub_row
    L = actions.L
    choice_row = np.empty(actions.n_choices, np.int64)
    single = L == 1
    choice_row[single] = ref_row[actions.sub_ptr[:-1][single]]
    multi = np.flatnonzero(~single)
    row_ptr, cols, lo, hi = rows.row_ptr, rows.cols, rows.lo, rows.hi
    if len(multi):
        hull_ptr, h_cols, h_lo, h_hi, inverse = hull_rows(rows, ref_row, actions.sub_ptr, multi,
                                                          S, absent_lower)
        choice_row[multi] = len(rows.refs) + inverse
        row_ptr = np.concatenate([row_ptr, row_ptr[-1] + hull_ptr[1:]])
        cols = np.concatenate([cols, h_cols])
        lo = np.concatenate([lo, h_lo])
        hi = np.concatenate([hi, h_hi])
    state_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(actions.choice_state, minlength=S), out=state_ptr[1:])
    goal = np.append(labels.goal, False)
    avoid = np.append(labels.unsafe, True)  # the sink: leaving the domain fails the task
    return IMDP(state_ptr=state_ptr, choice_action=actions.choice_action, choice_row=choice_row,
                row_ptr=row_ptr, cols=cols, lo=lo, hi=hi, goal=goal, avoid=avoid,
                sub_ptr=actions.sub_ptr if keep_subregions else None,
                sub_rows=ref_row if keep_subregions else None)


def hull_rows(rows: ReferenceRows, ref_row: np.ndarray, sub_ptr: np.ndarray, multi: np.ndarray,
              S: int, absent_lower: float | None = 0.0):
    """Interval hull ``[min_l lo_l, max_l hi_l]`` of the sub-region rows of each choice in
    ``multi``; a successor missing from some sub-region row gets lower bound 0 (its mass there
    is inside that row's sink event), or with ``absent_lower=None`` the least lower bound of the
    rows that list it. Choices with the same set of sub-regions share a row.

    Returns
    -------
    hull_ptr : (U+1,), cols, lo, hi : hull rows of the U distinct sub-region sets;
    inverse : (len(multi),) hull row of each choice.
    """
    L = np.diff(sub_ptr)[multi]
    width = int(L.max())
    sets = np.full((len(multi), width), -1, np.int64)
    pos = ranges(np.zeros(len(multi), np.int64), L)
    sets[np.repeat(np.arange(len(multi)), L), pos] = ref_row[ranges(sub_ptr[multi], L)]
    uniq, inverse = np.unique(sets, axis=0, return_inverse=True)
    n_sub = (uniq >= 0).sum(axis=1)
    # Sets in chunks of about HULL_CHUNK entries: bounds the temporaries on fine grids.
    per_set = np.where(uniq >= 0, np.diff(rows.row_ptr)[np.maximum(uniq, 0)], 0).sum(axis=1)
    bounds = np.searchsorted(np.cumsum(per_set), np.arange(HULL_CHUNK, per_set.sum() + HULL_CHUNK,
                                                           HULL_CHUNK), side="right")
    parts = []
    for a, b in zip(np.r_[0, bounds[:-1]], bounds):
        if b > a:
            parts.append(_hull_chunk(rows, uniq[a:b], n_sub[a:b], S, absent_lower))
    counts = np.concatenate([p[0] for p in parts])
    hull_ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    cols, lo, hi = (np.concatenate([p[k] for p in parts]) for k in (1, 2, 3))
    return hull_ptr, cols, lo, hi, inverse.ravel()


HULL_CHUNK = 4_000_000


def _hull_chunk(rows: ReferenceRows, uniq: np.ndarray, n_sub: np.ndarray, S: int,
                absent_lower: float | None):
    """Hull rows of consecutive sub-region sets: (entries per set, cols, lo, hi)."""
    owner = np.repeat(np.arange(len(uniq)), n_sub)
    members = uniq[uniq >= 0]  # row-major: sets in order
    lens = np.diff(rows.row_ptr)[members]
    entry = ranges(rows.row_ptr[members], lens)
    key = np.repeat(owner, lens) * S + rows.cols[entry]
    order = np.argsort(key, kind="stable")
    key, entry = key[order], entry[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    listed_by = np.diff(np.r_[start, len(key)])
    lo = np.minimum.reduceat(rows.lo[entry], start)
    hi = np.maximum.reduceat(rows.hi[entry], start)
    group_set = key[start] // S
    if absent_lower is not None:
        lo = np.where(listed_by == n_sub[group_set], lo, absent_lower)
    return np.bincount(group_set, minlength=len(uniq)), key[start] % S, lo, hi
