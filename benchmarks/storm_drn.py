"""Storm on a DRN file, as one process: ``python -m benchmarks.storm_drn MODEL.drn K``.

Prints one JSON object: the seconds Storm spent parsing the file and checking
``Pmax=? [ !"unsafe" U<=K "goal" ]`` with robust (nature minimises: the certified lower bound)
and cooperative resolution (the optimistic upper value), and the lower values' mean.
``K = inf``: the unbounded ``Pmax=? [ !"unsafe" U "goal" ]``, robust only (Storm's value
iteration to an absolute precision of 1e-6).
"""

from __future__ import annotations

import json
import sys
import time


def main(path: str, horizon: str) -> None:
    t0 = time.perf_counter()
    import stormpy

    t1 = time.perf_counter()
    model = stormpy.build_model_from_drn[stormpy.Interval](path)
    t2 = time.perf_counter()
    bound = "" if horizon == "inf" else f"<={int(horizon)}"
    prop = stormpy.parse_properties(f'Pmax=? [ !"unsafe" U{bound} "goal" ]')[0]
    env = stormpy.Environment()
    if horizon == "inf":
        mm = env.solver().min_max()  # references into env (pybind)
        mm.precision = stormpy.Rational(1e-6)
        mm.relative_termination_criterion = False
    values = {}
    for mode in ("ROBUST",) if horizon == "inf" else ("ROBUST", "COOPERATIVE"):
        res = stormpy.model_checking(model, prop, environment=env,
                                     uncertainty_resolution_mode=getattr(
                                         stormpy.UncertaintyResolutionMode, mode))
        values[mode] = res.get_value_vector()
    t3 = time.perf_counter()
    lower = values["ROBUST"]
    print(json.dumps({"import_s": t1 - t0, "parse_s": t2 - t1, "check_s": t3 - t2,
                      "states": model.nr_states, "transitions": model.nr_transitions,
                      "mean_lower": sum(lower) / len(lower)}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
