"""``make bench``: run every case in its own process, write benchmarks/results.json and a table.

Usage::

    python -m benchmarks.run                 # all cases
    python -m benchmarks.run di22_mtp growth # some cases
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.cases import CASES

HERE = Path(__file__).resolve().parent


def run_case(name: str, env: dict) -> dict:
    proc = subprocess.run([sys.executable, "-m", "benchmarks.cases", name], cwd=HERE.parent,
                          env=env, capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:] or ["failed"]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def summary_lines(res: dict) -> list[str]:
    """The readable table: one line per target, with the ratio to the peer where one exists."""
    lines = []

    def add(what: str, value: float | None, target: str, peer: str = "") -> None:
        v = "n/a" if value is None else f"{value:.3f} s"
        lines.append(f"{what:<52} {v:>12}  {target:<14} {peer}")

    get = lambda case, *keys: _dig(res.get(case, {}), keys)  # noqa: E731
    t = get("di22_mtp", "rmdp", "total_s")
    add("double integrator 22x22 MTP build+solve", t, "<= 0.5 s",
        f"paper 43.7 s ({43.7 / t:.0f}x)" if t else "")
    t = get("di_table", "total_s")
    add("double integrator, all five partitions (MTP)", t, "<= 2 s",
        f"paper 126.5 s ({126.5 / t:.0f}x)" if t else "")
    add("Example 1 (50x50) MTP build+solve", get("example1", "total_s"), "<= 1 s")
    t = get("di44_stp", "total_s")
    add("double integrator 44x44 STP build+solve", t, "<= 1 s",
        f"seed code 41.8 s ({41.8 / t:.0f}x)" if t else "")
    tb, ts = get("solver_bundled", "solve_s"), get("solver_storm", "solve_s")
    # Not like for like (solver only vs Storm's build + check, PRISM's whole process): the
    # like-for-like table is the `like_for_like` case below.
    add("robust VI 50k states / 5M transitions, K=50", tb, "<= Storm",
        f"Storm build+check {ts:.2f} s" if tb and ts else "Storm n/a")
    bpt = get("solver_bundled", "bytes_per_transition")
    lines.append(f"{'  ... memory (model + solve)':<52} {bpt:>9} B/tr  <= 48 B/tr")
    tp = get("solver_prism", "solve_s")
    add("  ... versus PRISM", tb, "<= 0.25 PRISM",
        f"PRISM whole {tp:.2f} s" if tb and tp else "PRISM n/a")
    add("2-D 200x200 (Example-1 dynamics) MTP build+solve", get("scale_2d", "total_s"),
        "<= 60 s", f"peak {get('scale_2d', 'peak_mb')} MB")
    t3 = get("scale_3d", "mtp", "total_s")
    add("3-D 51,200 cells (triple integrator) MTP", t3, "<= 300 s",
        f"peak {get('scale_3d', 'peak_mb')} MB")
    t = get("spec_inf", "plain", "solve_s")
    add("44x44 STP reach-avoid, horizon inf (tol 1e-6), solve", t, "<= 2 s",
        f"{get('spec_inf', 'plain', 'iterations')} iterations" if t else "")
    td = get("spec_inf", "dfa", "solve_s")
    add("  ... 3-state DFA task 'F (a & F b)', solve", td, "<= 3x plain",
        f"{get('spec_inf', 'dfa_over_plain')}x plain" if td else "")
    g = res.get("growth", {})
    if "rows" in g:
        lines.append("")
        lines.append("growth (Example-1 dynamics, <= 8 actions per cell):")
        lines.append(f"{'cells/axis':>10} {'cells':>8} {'state-act':>10} {'transitions':>12} "
                     f"{'pooled':>10} {'build s':>8} {'solve s':>8} {'peak MB':>8}")
        for r in g["rows"]:
            lines.append(f"{r['cells_per_axis']:>10} {r['cells']:>8} {r['state_actions']:>10} "
                         f"{r['transitions']:>12} {r['pooled_entries']:>10} {r['build_s']:>8.3f} "
                         f"{r['solve_s']:>8.3f} {r['peak_mb']:>8}")
        lines.append(f"log-log slope of build time: vs transitions "
                     f"{g['build_time_vs_transitions_loglog_slope']}, vs cells "
                     f"{g['build_time_vs_cells_loglog_slope']}")
    return lines + whole_process_lines(res)


def whole_process_lines(res: dict) -> list[str]:
    """Whole-process figures (the commands as a user times them) beside the in-process ones."""
    lines: list[str] = []
    st, cli = res.get("startup", {}), res.get("cli", {})
    if st or cli:
        lines += ["", f"whole process (best of runs) vs in process; {st.get('load') or ''}"
                  f"{'; cli ' + cli['load_before'] if cli.get('load_before') else ''}",
                  f"{'command':<52} {'whole s':>8} {'inside s':>9}  {'target':<8} {'peak MB':>8}"]

    def row(what, whole, inside, target="", peak=None):
        w = "n/a" if whole is None else f"{whole:.3f}"
        i = "-" if inside is None else f"{inside:.3f}"
        p = "" if peak is None else f"{peak:.0f}"
        lines.append(f"{what:<52} {w:>8} {i:>9}  {target:<8} {p:>8}")

    for key, what in (("version", "mtimdp --version"), ("help", "mtimdp --help")):
        if key in st:
            row(what, st[key]["wall_s"], None, "<= 0.3", st[key]["peak_mb"])
    if "python_itself_s" in st:
        row("  (python -c pass, for scale)", st["python_itself_s"], None)
    names = {"di22_mtp": ("double integrator 22x22 MTP build+solve", "<= 1.0"),
             "di44_stp": ("double integrator 44x44 STP build+solve", "<= 1.5"),
             "example1": ("Example 1 (50x50) MTP build+solve", ""),
             "scale_2d": ("200x200 MTP build+solve (--no-prism)", ""),
             "scale_3d": ("3-D 51,200 cells MTP build+solve (--no-prism)", "")}
    for key, (what, target) in names.items():
        c = cli.get(key)
        if c:
            row(what, c["whole_s"], c["in_process_s"], target, c["peak_mb"])
    if "di_table" in cli:
        row("all five partitions: compare mtp --no-rmdp", cli["di_table"]["whole_s"], None, "",
            cli["di_table"]["peak_mb"])
    nc = res.get("numba_cache", {})
    if "first_process" in nc:
        row("numba kernel, 1st process (compiles, cache=True)", nc["first_process"]["wall_s"],
            nc["first_process"]["first_solve_s"])
        row("numba kernel, 2nd process (loads the cache)", nc["second_process"]["wall_s"],
            nc["second_process"]["first_solve_s"])
    lf = res.get("like_for_like", {})
    if "mtimdp" in lf:
        lines += ["", f"like for like: one exported model ({lf['states']} states, "
                  f"{lf['transitions']} transitions, .tra {lf['tra_mb']} MB, K = 50), each tool "
                  f"one process; {lf.get('load_before', '')}",
                  f"{'tool':<28} {'whole s':>8} {'read s':>8} {'solver s':>9} {'peak MB':>8}  what"]
        for key, name in (("mtimdp", "mtimdp solve big.tra"), ("storm", "Storm (stormpy), DRN"),
                          ("prism", "PRISM 4.10.1 -importmodel"), ("dynabs", "DynAbs")):
            t = lf.get(key, {})
            if "whole_s" not in t:
                lines.append(f"{name:<28} {'n/a':>8}  {t.get('skipped') or t.get('error')}")
                continue
            read = t.get("parse_s")
            read = (read + t.get("model_s", 0.0)) if read is not None else None
            r = "n/a" if read is None else f"{read:.2f}"
            sv = "n/a" if t.get("solver_s") is None else f"{t['solver_s']:.2f}"
            lines.append(f"{name:<28} {t['whole_s']:>8.2f} {r:>8} {sv:>9} {t['peak_mb']:>8.0f}  "
                         f"{t.get('what', '')}")
    dd = res.get("dynabs_di", {})
    if "22x22" in dd:
        lines += ["", f"DynAbs side by side, the paper's double integrator (STP, 20000 samples, "
                  f"K = 5), whole process; {dd.get('load_before', '')}",
                  f"{'partition':<10} {'DynAbs wall / CPU s':>20} {'mtimdp wall / CPU s':>20} "
                  f"{'ratio':>6} {'pairs DynAbs / mtimdp':>22}"]
        for key in ("22x22", "44x44"):
            a, b = dd[key]["dynabs"], dd[key]["mtimdp"]
            lines.append(f"{key:<10} {a['wall_s']:>11.2f} / {a['cpu_s']:<6.2f} "
                         f"{b['whole_s']:>11.2f} / {b['cpu_s']:<6.2f} "
                         f"{a['wall_s'] / b['whole_s']:>5.0f}x {a['pairs']:>11} / "
                         f"{b['state_actions']}")
    elif dd:
        lines += ["", f"DynAbs side by side: {dd.get('skipped') or dd.get('error')}"]
    ps = res.get("parse_sizes", {})
    if "rows" in ps:
        lines += ["", f"reading a .tra (read_prism, whole process, best of 2; compiled pass from "
                  f"{ps['min_bytes'] >> 20} MB); {ps.get('load_before', '')}",
                  f"{'transitions':>12} {'MB':>7} {'compiled s':>11} {'(parse+model)':>14} "
                  f"{'numpy s':>8} {'(parse+model)':>14}"]
        for r in ps["rows"]:
            c, n = r["compiled"], r["numpy"]
            lines.append(f"{r['transitions']:>12} {r['tra_mb']:>7} {c['whole_s']:>11.3f} "
                         f"{c['parse_s'] + c['model_s']:>14.3f} {n['whole_s']:>8.3f} "
                         f"{n['parse_s'] + n['model_s']:>14.3f}")
        lines.append(f"{'compiled pass, first process (empty numba cache)':<52} "
                     f"{ps.get('compiled_first_process_s')} s")
    nz = res.get("npz_200", {})
    if "advice_off" in nz:
        lines += ["", f"abstraction.npz at 200x200, one process each; {nz.get('load_before', '')}",
                  f"{'numpy huge-page advice':<24} {'build s':>8} {'save s':>7} {'load s':>7} "
                  f"{'(read+verify)':>14} {'save %':>7} {'load %':>7} {'MB':>6}  "
                  "save runs / load runs s"]
        for key, what in (("advice_off", "off (the mtimdp command)"), ("advice_on", "on")):
            z = nz[key]
            if "build_s" in z:
                lines.append(f"{what:<24} {z['build_s']:>8.2f} {z['save_s']:>7.2f} "
                             f"{z['load_s']:>7.2f} {z['read_verify_s']:>14.2f} "
                             f"{z['save_percent_of_build']:>7} {z['load_percent_of_build']:>7} "
                             f"{z['file_mb']:>6}  {_runs(z, 'save')} / {_runs(z, 'load')}")
    return lines


def _dig(d: dict, keys: tuple) -> float | None:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _runs(z: dict, what: str) -> str:
    return " ".join(f"{x:.2f}" for x in z.get(f"{what}_runs_s", []))


def main(argv: list[str]) -> None:
    names = argv or list(CASES)
    out_dir = tempfile.mkdtemp(prefix="mtimdp-bench-")
    env = {**os.environ, "MTIMDP_BENCH_OUT": out_dir, "PYTHONPATH": str(HERE.parent)}
    results_path = HERE / "results.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    try:
        for name in names:
            print(f"running {name} ...", file=sys.stderr, flush=True)
            results[name] = run_case(name, env)
    finally:  # the cases' files (about 1 GB): this run's own folder only
        shutil.rmtree(out_dir, ignore_errors=True)
    results_path.write_text(json.dumps(results, indent=2) + "\n")
    print("\n".join(summary_lines(results)))


if __name__ == "__main__":
    main(sys.argv[1:])
