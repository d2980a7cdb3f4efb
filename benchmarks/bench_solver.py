"""Benchmark of the bundled robust value iterator on a large random interval MDP.

The model mimics a grid abstraction: ~50,000 states, ~10 choices per state, ~10 successors per
row (~5M transitions), successors close to the state's index (locality), feasible intervals around
a random distribution. Every choice has its own row (no pooling), which is the worst case for the
solver. Storm is benchmarked elsewhere.

Usage::

    python3 -m benchmarks.bench_solver            # from the repository root
    python3 benchmarks/bench_solver.py --states 20000 --horizon 20

``run()`` returns the figures as a dict so ``benchmarks/run.py`` can collect them.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
import tracemalloc

import numpy as np

from mtimdp_cli.imdp import IMDP
from mtimdp_cli.solvers.bundled import solve
from mtimdp_cli.solvers.kernels import numba_available


def random_model(states: int = 50_000, choices: int = 10, successors: int = 10,
                 seed: int = 0) -> IMDP:
    """A random feasible iMDP with grid-like locality.

    Parameters
    ----------
    states : int
        S; 2% of the states are goal, 2% avoid (disjoint).
    choices : int
        Choices per state (labels 0..choices-1), each with its own row.
    successors : int
        Successors per row: distinct states within about ``2 * successors`` of the state
        (indices wrap around), so ``successors`` must stay well below ``states``.
    seed : int
        Seed of the generator.

    Returns
    -------
    IMDP
        ``states * choices`` rows and ``states * choices * successors`` transitions.
    """
    rng = np.random.default_rng(seed)
    S, C, L = states, states * choices, successors
    state_ptr = np.arange(S + 1, dtype=np.int64) * choices
    choice_action = np.tile(np.arange(choices, dtype=np.int64), S)
    # Distinct increasing offsets (steps 1..3) around the state, wrapped onto 0..S-1 and sorted
    # within the row again: distinct as long as the span (< 3 L) is below S.
    steps = rng.integers(1, 4, size=(C, L), dtype=np.int64)
    cols = np.cumsum(steps, axis=1)
    del steps
    cols += (np.repeat(np.arange(S, dtype=np.int64), choices) - L)[:, None]
    cols %= S
    cols.sort(axis=1)
    # A random distribution per row, then an interval of random width around each mass.
    p = rng.random((C, L)) + 0.1
    p /= p.sum(axis=1, keepdims=True)
    lo = p * (1.0 - 0.3 * rng.random((C, L)))
    hi = np.minimum(1.0, p * (1.0 + 0.3 * rng.random((C, L))) + 1e-3)
    del p
    labels = rng.random(S)
    goal = labels < 0.02
    avoid = labels > 0.98
    return IMDP(state_ptr=state_ptr, choice_action=choice_action,
                choice_row=np.arange(C, dtype=np.int64),
                row_ptr=np.arange(C + 1, dtype=np.int64) * L, cols=cols.ravel(),
                lo=lo.ravel(), hi=hi.ravel(), goal=goal, avoid=avoid)


def _model_bytes(imdp: IMDP) -> int:
    return sum(getattr(imdp, name).nbytes for name in
               ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols", "lo", "hi",
                "goal", "avoid"))


def _peak_rss_mb() -> float:
    # ru_maxrss is in KiB on Linux.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(states: int = 50_000, choices: int = 10, successors: int = 10, horizon: int = 50,
        kernels: tuple[str, ...] | None = None, seed: int = 0) -> dict:
    """Build the random model and time ``solve`` with each kernel.

    Parameters
    ----------
    states, choices, successors, seed
        Passed to :func:`random_model`.
    horizon : int
        K of the timed solves.
    kernels : tuple of str, optional
        Kernels to time; default ``("numba", "numpy")`` (``("numpy",)`` without numba).

    Returns
    -------
    dict
        Model sizes, build time, and per kernel: wall time of the solve, time per step,
        warm-up (JIT compile or cache load) time, the extra memory the solve allocated through
        numpy (tracemalloc peak of a 2-step solve, bytes per transition) and the process's peak
        RSS so far. The kernels' lower bounds are also compared (max abs difference).
    """
    if kernels is None:
        kernels = ("numba", "numpy") if numba_available() else ("numpy",)
    t0 = time.perf_counter()
    imdp = random_model(states, choices, successors, seed)
    build = time.perf_counter() - t0
    T = len(imdp.cols)
    out: dict = {"states": imdp.n_states, "choices": imdp.n_choices, "rows": imdp.n_rows,
                 "transitions": T, "horizon": horizon, "build_s": build,
                 "model_bytes_per_transition": _model_bytes(imdp) / T,
                 "peak_rss_after_build_mb": _peak_rss_mb(), "kernels": {}}
    tiny = random_model(50, 2, 3, seed)
    lowers = {}
    for name in kernels:
        t0 = time.perf_counter()
        solve(tiny, 2, kernel=name)  # JIT compilation (or cache load) is not the solve's cost
        warmup = time.perf_counter() - t0
        tracemalloc.start()
        solve(imdp, 2, kernel=name)
        _, traced_peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        t0 = time.perf_counter()
        sol = solve(imdp, horizon, kernel=name)
        wall = time.perf_counter() - t0
        lowers[name] = sol.lower
        out["kernels"][name] = {
            "solve_s": wall,
            "per_step_s": wall / max(horizon, 1),
            "warmup_s": warmup,
            "solve_extra_bytes_per_transition": traced_peak / T,
            "total_bytes_per_transition": (traced_peak + _model_bytes(imdp)) / T,
            "peak_rss_mb": _peak_rss_mb(),
            "mean_lower": float(sol.lower.mean()),
            "mean_upper": float(sol.upper.mean()),
        }
    if len(lowers) > 1:
        first, *rest = lowers.values()
        out["max_abs_diff_between_kernels"] = max(float(np.abs(first - x).max()) for x in rest)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=50_000)
    parser.add_argument("--choices", type=int, default=10)
    parser.add_argument("--successors", type=int, default=10)
    parser.add_argument("--horizon", type=int, default=50)
    parser.add_argument("--kernel", action="append", choices=("numpy", "numba"),
                        help="kernel to time (repeatable; default: all available)")
    parser.add_argument("--json", action="store_true", help="print the result dict as JSON")
    args = parser.parse_args(argv)
    res = run(args.states, args.choices, args.successors, args.horizon,
              tuple(args.kernel) if args.kernel else None)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"model: {res['states']} states, {res['choices']} choices, {res['transitions']} "
          f"transitions (built in {res['build_s']:.2f} s, "
          f"{res['model_bytes_per_transition']:.1f} B/transition)")
    for name, k in res["kernels"].items():
        print(f"{name:6s} K={res['horizon']}: {k['solve_s']:.3f} s total, "
              f"{k['per_step_s'] * 1e3:.1f} ms/step (warm-up {k['warmup_s']:.2f} s); "
              f"solve extra memory {k['solve_extra_bytes_per_transition']:.1f} B/transition, "
              f"model + solve {k['total_bytes_per_transition']:.1f} B/transition; "
              f"peak RSS {k['peak_rss_mb']:.0f} MB")
    if "max_abs_diff_between_kernels" in res:
        print(f"max |lower_numba - lower_numpy| = {res['max_abs_diff_between_kernels']:.2e}")


if __name__ == "__main__":
    main()
