"""Closed-loop Monte Carlo check of the certified bounds.

Every start is simulated ``runs`` times under the refined controller for K steps with noise drawn
from a source independent of the build's samples. A trajectory SUCCEEDS iff it is in a goal cell at
some time ``t in 0..K`` before it enters an unsafe cell or leaves the domain (a start in a goal
cell succeeds at t = 0): the iMDP's reach-avoid semantics (``V_K = 1_goal``, avoid and the sink
absorbing with value 0). A trajectory in a cell where the policy has no action at that step FAILS:
it cannot be steered, and the iMDP gives such a state value 0, so counting it as a failure is what
the bound is about.

Lumped controllers (``lump`` T > 1): the TRUE per-step system is simulated, T per-step inputs
and T noise draws per step of the abstraction. The certified event is the one above with the
labels checked at the lumped times 0, T, 2T, ... only (what the bound speaks of); the
*every-step* event also fails a trajectory that is in an unsafe cell or outside the domain at
any intermediate time step before it succeeds. Only the first is certified; the second is
reported beside it (``every_step_successes``), never compared with the bound.

Per start, the success count gives a two-sided Clopper-Pearson interval at level ``1 - delta``;
``violation`` means its upper end lies below the certified lower bound of the start's cell, i.e.
the data contradict the bound at significance delta. With S starts tested, false alarms occur with
probability at most ``S * delta`` even when every bound holds (and the bounds themselves hold with
confidence ``1 - alpha`` over the build's samples).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import Config
from .controller import Controller, Status
from .errors import InputError, MtimdpError
from .noise import generate, load_samples
from .nonlinear import NonlinearSystem
from .system import LinearSystem

#: Added to the config's noise seed for the default simulation seed: the build drew its samples
#: from ``default_rng(noise.seed)``, and reusing that stream would replay the training noise.
FRESH_SEED_OFFSET = 1_000_003
#: Trajectories advanced together; bounds peak memory (a few hundred MB at most).
CHUNK = 1 << 18

#: Outcome codes of a trajectory.
GOAL, UNSAFE, OUTSIDE, NO_ACTION, TIMEOUT = 0, 1, 2, 3, 4
OUTCOMES = ("goal", "unsafe", "outside", "no_action", "timeout")

NoiseDraw = Callable[[np.random.Generator, int], np.ndarray]


@dataclass(frozen=True)
class NoiseSource:
    """A noise sampler ``draw(rng, count) -> (count, n)`` with a description for reports."""

    draw: NoiseDraw
    description: str
    warnings: tuple[str, ...] = ()

    def __call__(self, rng: np.random.Generator, count: int) -> np.ndarray:
        return self.draw(rng, count)


def fresh_seed(config: Config) -> int:
    """Default simulation seed: the config's noise seed + ``FRESH_SEED_OFFSET``."""
    return int(config.noise.seed) + FRESH_SEED_OFFSET


def noise_source(config: Config, spec: str | None = None) -> NoiseSource:
    """The noise the closed loop is simulated with.

    Parameters
    ----------
    config : Config
    spec : str or None
        ``None`` or ``"config"``: the config's generator (then simulate with a fresh seed, see
        :func:`fresh_seed`; not available when the config records samples_file).
        ``"file:PATH"``: held-out recorded samples (.npy/.csv, one per row), drawn uniformly with
        replacement.

    Returns
    -------
    NoiseSource

    Raises
    ------
    MtimdpError
        Unknown spec, or ``config`` with a samples-file config.
    InputError
        Unreadable or malformed samples file.
    """
    n = config.ndim
    nz = config.noise
    if spec is None or spec == "config":
        if nz.generator is None:
            raise MtimdpError(
                f"noise source: {config.source} records its noise as samples "
                f"(noise.samples_file), not a generator: give held-out samples as 'file:PATH'")
        kind, params = nz.generator, nz.params
        return NoiseSource(draw=lambda rng, count: generate(kind, params, count, rng, n),
                           description=f"the config's {kind} generator")
    if spec.startswith("file:") and len(spec) > len("file:"):
        path = Path(spec[len("file:"):])
        if not path.is_file():
            raise InputError(path, "held-out noise samples file not found")
        data = load_samples(path, n)
        warnings: tuple[str, ...] = ()
        if nz.samples_file is not None and path.resolve() == Path(nz.samples_file).resolve():
            warnings = (f"{path} is the file the abstraction was built from: the simulation "
                        "reuses the training samples and is not an independent check",)
        return NoiseSource(draw=lambda rng, count: data[rng.integers(0, len(data), size=count)],
                           description=f"samples {path} ({len(data)}, with replacement)",
                           warnings=warnings)
    raise MtimdpError(f"noise source: expected 'config' or 'file:PATH', got {spec!r}")


def default_starts(controller: Controller, all_cells: bool = False) -> np.ndarray:
    """Centres of the cells with an action at k = 0 (or of every cell), increasing cell index.

    Returns
    -------
    (P, n) float64
    """
    cells = np.arange(controller.n_cells) if all_cells else controller.enabled_cells(0)
    return controller.grid.centres(cells)


def clopper_pearson(successes: np.ndarray, runs: np.ndarray | int,
                    delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided Clopper-Pearson interval at level ``1 - delta``.

    Parameters
    ----------
    successes : (P,) int
    runs : int or (P,) int
    delta : float in (0, 1)

    Returns
    -------
    lo, hi : (P,) float64 (``lo = 0`` at 0 successes, ``hi = 1`` at all successes).
    """
    k = np.asarray(successes, np.float64)
    n = np.broadcast_to(np.asarray(runs, np.float64), k.shape)
    with np.errstate(invalid="ignore"):
        # Quantiles of Beta(a, b): betaincinv(a, b, q) (scipy.stats would add ~0.5 s of import).
        from scipy.special import betaincinv

        lo = np.where(k > 0, betaincinv(np.maximum(k, 1), n - k + 1, delta / 2), 0.0)
        hi = np.where(k < n, betaincinv(k + 1, np.maximum(n - k, 1), 1 - delta / 2), 1.0)
    return lo, hi


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Per-start Monte Carlo estimates against the certified bounds.

    Parameters
    ----------
    starts : (P, n) float64
    cell : (P,) int64, cell of each start (``N`` = outside the domain).
    runs : int, trajectories per start.
    successes : (P,) int64
    outcomes : (P, 5) int64, counts per outcome (:data:`OUTCOMES` order).
    rate : (P,) float64, ``successes / runs``.
    ci_lower, ci_upper : (P,) float64, Clopper-Pearson interval at level ``1 - delta``.
    bound : (P,) float64, certified lower bound of the start's cell (0 outside the domain).
    violation : (P,) bool, ``ci_upper < bound``.
    delta, seed, horizon : the settings (horizon in steps of the abstraction).
    noise : str, description of the noise source.
    seconds : float, wall time.
    lump : int, time steps per step of the abstraction.
    every_step_successes : (P,) int64, successes of the every-step event (see the module
        docstring); equal to ``successes`` when ``lump == 1``.
    """

    starts: np.ndarray
    cell: np.ndarray
    runs: int
    successes: np.ndarray
    outcomes: np.ndarray
    rate: np.ndarray
    ci_lower: np.ndarray
    ci_upper: np.ndarray
    bound: np.ndarray
    violation: np.ndarray
    delta: float
    seed: int
    horizon: int
    noise: str = ""
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)
    lump: int = 1
    every_step_successes: np.ndarray | None = None
    every_step: bool = False  # the bounds (and ``successes``) are of the every-step event

    @property
    def n_starts(self) -> int:
        return len(self.starts)

    @property
    def n_violations(self) -> int:
        return int(self.violation.sum())

    def to_dict(self) -> dict:
        """The contents of simulation.json."""
        per_start = [
            {"start": self.starts[i].tolist(), "cell": int(self.cell[i]),
             "bound": float(self.bound[i]), "successes": int(self.successes[i]),
             "runs": self.runs, "rate": float(self.rate[i]),
             "ci": [float(self.ci_lower[i]), float(self.ci_upper[i])],
             "outcomes": dict(zip(OUTCOMES, self.outcomes[i].tolist(), strict=True)),
             "violation": bool(self.violation[i]),
             **({"every_step_successes": int(self.every_step_successes[i]),
                 "every_step_rate": float(self.every_step_successes[i] / self.runs)}
                if self.lump > 1 else {})}
            for i in range(self.n_starts)
        ]
        lumped = {} if self.lump == 1 else {
            "lump": self.lump, "horizon_steps": self.horizon * self.lump,
            "certified_event": "every step: also fails on an unsafe cell or leaving the domain "
                               "at any intermediate step (spec.every_step)" if self.every_step
            else f"goal / unsafe / outside checked at the lumped times (every {self.lump} "
                 f"steps): what the bound certifies",
            "every_step_event": "certified (spec.every_step): the rate and violations above "
                                "are of this event" if self.every_step else
                                "also fails on an unsafe cell or leaving the domain at any "
                                "intermediate step: checked by simulation only, not certified",
            "every_step_mean_rate": float(np.mean(self.every_step_successes) / self.runs)
            if self.n_starts else 0.0,
            "certified_mean_rate": float(np.mean(self.rate)) if self.n_starts else 0.0}
        return {"starts": self.n_starts, "runs": self.runs, "seed": self.seed,
                "horizon": self.horizon, **lumped, "delta": self.delta, "noise": self.noise,
                "violations": self.n_violations,
                "false_alarm_bound": min(1.0, self.n_starts * self.delta),
                "seconds": round(self.seconds, 6), **self.extra, "per_start": per_start}


#: A false-alarm bound ``starts x delta`` above this is explained (:func:`false_alarm_note`),
#: with the ``delta`` that brings it to ``FALSE_ALARM_AIM``.
FALSE_ALARM_WARN, FALSE_ALARM_AIM = 0.05, 0.01


def false_alarm_note(starts: int, delta: float) -> str:
    """What a false-alarm bound ``min(1, starts x delta)`` above ``FALSE_ALARM_WARN`` means and
    the ``delta`` that makes it ``FALSE_ALARM_AIM``; "" when it is small."""
    if starts * delta <= FALSE_ALARM_WARN:
        return ""
    from .abstraction import beta_for  # the same rounding as the suggested beta

    aim = beta_for(FALSE_ALARM_AIM, starts)
    return (f"false-alarm bound {min(1.0, starts * delta):.2g} = min(1, {starts} starts x delta "
            f"{delta:g}): even if every bound holds, up to {starts * delta:.3g} starts are "
            f"expected to be flagged by chance; simulate.delta {aim:g} (about "
            f"{FALSE_ALARM_AIM:g} / starts; or simulate --delta) makes it {starts * aim:.2g}")


def simulate(controller: Controller, noise_draw: NoiseDraw, starts: np.ndarray, runs: int,
             seed: int, delta: float = 1e-3, progress: bool = False,
             steps: int | None = None, system: LinearSystem | NonlinearSystem | None = None,
             every_step: bool = False) -> SimulationResult:
    """Monte Carlo estimate of the reach-avoid probability of each start under the controller.

    Parameters
    ----------
    controller : Controller
    noise_draw : callable ``(rng, count) -> (count, n)``
        Noise sampler (see :func:`noise_source`).
    starts : (P, n) float
        Initial states.
    runs : int >= 1
        Trajectories per start.
    seed : int
        Seed of the simulation's generator; equal inputs give equal results (trajectories are
        advanced in fixed chunks of ``CHUNK``, so the draws do not depend on the machine).
    delta : float in (0, 1)
        Level of the Clopper-Pearson intervals.
    progress : bool
        Show a progress bar over the trajectory chunks on stderr.
    steps : int, optional
        Trajectory length for a stationary (infinite-horizon) controller (default 200).
    system : LinearSystem, optional
        The TRUE per-step system the trajectories follow (:func:`true_system`); default the
        controller's nominal one.
    every_step : bool
        The bounds certify every time step (``spec.every_step``): a start's rate, interval and
        violation are those of the every-step event.

    Returns
    -------
    SimulationResult
    """
    import time

    from tqdm import tqdm

    t0 = time.perf_counter()
    starts = np.asarray(starts, np.float64)
    n = controller.ndim
    if starts.ndim != 2 or starts.shape[1] != n:
        raise ValueError(f"starts must have shape (P, {n}), got {starts.shape}")
    if runs < 1:
        raise ValueError("runs must be >= 1")
    if not 0 < delta < 1:
        raise ValueError("delta must be in (0, 1)")
    if not np.all(np.isfinite(starts)):
        raise ValueError("starts must be finite")
    rng = np.random.default_rng(seed)
    extra = {} if controller.format_version == 1 else {
        "task": controller.task, "steps": steps_of(controller, steps)}
    P = len(starts)
    total = P * runs
    outcome = np.empty(total, np.int8)
    strayed = np.zeros(total, bool)
    # Start-major order: trajectory i belongs to start i // runs, so per-start counts are a reshape.
    chunks = range(0, total, CHUNK)
    for lo in tqdm(chunks, desc="simulate", unit="chunk", disable=not progress, leave=False,
                   delay=0.5):
        idx = np.arange(lo, min(lo + CHUNK, total))
        outcome[idx], strayed[idx], _ = rollout_steps(
            controller, noise_draw, starts[idx // runs], rng, steps=steps, system=system)
    key = (np.arange(total) // runs) * len(OUTCOMES) + outcome
    counts = np.bincount(key, minlength=P * len(OUTCOMES)).reshape(P, len(OUTCOMES))
    every = np.bincount(np.arange(total)[(outcome == GOAL) & ~strayed] // runs, minlength=P)
    every_step = every_step and controller.lump > 1
    successes = every if every_step else counts[:, GOAL]
    ci_lo, ci_hi = clopper_pearson(successes, runs, delta)
    cell = controller.grid.locate(starts)
    bound = np.where(cell < controller.n_cells,
                     controller.lower_bound[np.minimum(cell, controller.n_cells - 1)], 0.0)
    return SimulationResult(starts=starts, cell=cell, runs=int(runs), successes=successes,
                            outcomes=counts, rate=successes / runs, ci_lower=ci_lo,
                            ci_upper=ci_hi, bound=bound, violation=ci_hi < bound,
                            delta=float(delta), seed=int(seed), horizon=controller.horizon,
                            seconds=time.perf_counter() - t0, lump=controller.lump,
                            every_step_successes=every.astype(np.int64), extra=extra,
                            every_step=every_step)


def true_system(config: Config, model: str, seed: int) -> LinearSystem | NonlinearSystem | None:
    """The per-step system a simulation runs (``simulate.model``): None for the nominal linear
    one, vertex I of ``system.models``, or a random member of the hull (weights and eta drawn
    from ``seed``). A nonlinear config's truth is its drift f (with eta from
    ``system.q_uncertain`` for a vertex or random model)."""
    ms = config.models
    if model == "nominal" or ms is None:
        member = None
    elif model == "random":
        member = ms.random_member(np.random.default_rng([seed, 7]), config.u_lower,
                                  config.u_upper)
    else:
        member = ms.vertex(int(model.split(":")[1]), config.u_lower, config.u_upper)
    if config.drift is None:
        return member
    q = config.q if member is None else member.q
    return NonlinearSystem(drift=config.drift, B=config.B, q=q, u_lower=config.u_lower,
                           u_upper=config.u_upper)


def steps_of(controller: Controller, steps: int | None) -> int:
    """Trajectory length: K, or ``steps`` (default 200) for a stationary policy."""
    return int(steps or 200) if controller.stationary else controller.horizon


def rollout(controller: Controller, noise_draw: NoiseDraw, x0: np.ndarray,
            rng: np.random.Generator, record: bool = False, steps: int | None = None,
            system: LinearSystem | NonlinearSystem | None = None
            ) -> tuple[np.ndarray, np.ndarray | None]:
    """Run R closed-loop trajectories (vectorized over trajectories).

    Parameters
    ----------
    controller, noise_draw
    x0 : (R, n) initial states.
    rng : generator; noise is drawn only for trajectories still running.
    record : also return the visited states.
    steps : length of a stationary (infinite-horizon) controller's trajectories (default 200).
    system : the true per-step system (default the controller's nominal one).

    Returns
    -------
    outcome : (R,) int8, :data:`OUTCOMES` codes (labels at the lumped times).
    path : (R, K T + 1, n) float64, every time step, NaN after a trajectory ended, or None.
    """
    outcome, _, path = rollout_steps(controller, noise_draw, x0, rng, record, steps, system)
    return outcome, path


def rollout_steps(controller: Controller, noise_draw: NoiseDraw, x0: np.ndarray,
                  rng: np.random.Generator, record: bool = False, steps: int | None = None,
                  system: LinearSystem | NonlinearSystem | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`rollout`, also returning ``strayed`` (R,) bool.

    The certified event reads the task at the lumped times 0, T, 2T, ...: a reach-type task
    succeeds in a goal cell (reach-avoid, reach) or when the automaton, advanced on the label of
    the state at each lumped time, accepts (temporal); it fails on an unsafe cell, outside the
    domain, or in a cell without an action; safety succeeds when none of those happens.
    ``strayed``: the trajectory was in an unsafe cell or outside the domain at an intermediate
    time step (between lumped times) before its outcome; the *every-step* event is the
    certified one without straying. Always False when ``lump == 1``.
    """
    R, T = len(x0), controller.lump
    K = steps_of(controller, steps)
    truth = controller.system if system is None else system
    grid, N = controller.grid, controller.n_cells
    safety = controller.task == "safety"
    accepting = None if controller.automaton is None else \
        np.asarray(controller.automaton["accepting"], bool)
    x = np.array(x0, np.float64)
    outcome = np.full(R, TIMEOUT, np.int8)
    strayed = np.zeros(R, bool)
    path = np.full((R, K * T + 1, x.shape[1]), np.nan) if record else None

    def settle(ids: np.ndarray, states: np.ndarray, q: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Record terminal outcomes; return the mask of running trajectories and all cells."""
        cell = grid.locate(states)
        out = cell >= N
        safe = np.where(out, 0, cell)
        unsafe = ~out & controller.unsafe[safe]
        done = np.zeros(len(ids), bool)
        if not safety:
            done = ~out & ~unsafe & (controller.goal[safe] if accepting is None else accepting[q])
        outcome[ids[out]] = OUTSIDE
        outcome[ids[unsafe]] = UNSAFE
        outcome[ids[done]] = GOAL
        return ~(out | unsafe | done), cell

    alive = np.arange(R)
    q = controller.initial_state(x)
    if record:
        path[:, 0] = x
    keep, cell = settle(alive, x, q)
    alive, x, cell, q = alive[keep], x[keep], cell[keep], q[keep]
    for k in range(K):  # loop over steps; everything within a step is vectorized
        if not len(alive):
            break
        res = controller.input(x, k, q=q, cell=cell)
        stuck = res.status != Status.OK
        outcome[alive[stuck]] = NO_ACTION
        go = ~stuck
        alive, x, q, u = alive[go], x[go], q[go], res.inputs(T)[go]
        if not len(alive):
            break
        for i in range(T):  # the true per-step system; labels between lumped times only noted
            x = truth.step(x, u[:, i], noise_draw(rng, len(alive)))
            if record:
                path[alive, k * T + i + 1] = x
            if i < T - 1:
                c = grid.locate(x)
                out = c >= N
                strayed[alive[out | controller.unsafe[np.where(out, 0, c)]]] = True
        q = controller.advance(q, x)
        keep, cell = settle(alive, x, q)
        alive, x, cell, q = alive[keep], x[keep], cell[keep], q[keep]
    if safety:  # survived every step
        outcome[alive] = GOAL
    return outcome, strayed, path
