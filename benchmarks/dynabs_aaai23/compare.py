"""mtimdp against DynAbs on the AAAI23 suite, side by side.

Runs `mtimdp run CONFIG --out DIR --json` on each config of configs/dynabs_aaai23/ as a whole
process under /usr/bin/time -v (wall time, peak RSS), notes the 1-minute load before and after,
and prints a markdown table against benchmarks/dynabs_aaai23/measured.json (DynAbs run here by
run_dynabs.sh).

    python -m benchmarks.dynabs_aaai23.compare [NAME ...] [--no-simulate] [--save FILE]
        [--mtimdp PATH] [--timeout S] [--table-only]

NAME: config names without .yaml (default: all). --table-only: no runs, the table from --save's
file. --dynabs-only: DynAbs's runs alone, from measured.json. Columns: enabled state-action
pairs; mean certified lower bound over all cells (DynAbs:
PRISM's vector over its partition cells, 1 - value for 'avoid'); fraction of cells with a
positive bound; the closed-loop figure each tool reports (mtimdp: certified mean rate of
`simulate` and its violations; DynAbs: only the drone's experiment, fraction of cells whose
simulated rate is >= the bound at f = 1); whole-process wall seconds and peak RSS (MB) of each,
and the ratios DynAbs / mtimdp.

Which DynAbs run a config is compared with: the run of the same name, except where the config
has a finite horizon K and DynAbs's run_experiments_AAAI23.sh is unbounded: then NAME_T<K>
(DynAbs with --timebound K). Both are in measured.json.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs" / "dynabs_aaai23"
MEASURED = Path(__file__).resolve().parent / "measured.json"


def load1() -> float:
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def horizon_of(cfg: Path) -> str:
    m = re.search(r"^horizon:\s*(\S+)", cfg.read_text(), re.M)
    return m.group(1) if m else "inf"


def dynabs_key(name: str, cfg: Path, measured: dict) -> str | None:
    h = horizon_of(cfg)
    if h not in ("inf", ".inf") and f"{name}_T{h}" in measured:
        return f"{name}_T{h}"
    return name if name in measured else None


def parse_time_v(text: str) -> dict:
    out = {}
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", text)
    if m:
        wall = 0.0
        for p in m.group(1).split(":"):
            wall = wall * 60 + float(p)
        out["wall_s"] = round(wall, 2)
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    if m:
        out["peak_rss_mb"] = round(int(m.group(1)) / 1024)
    u = re.search(r"User time \(seconds\): ([\d.]+)", text)
    s = re.search(r"System time \(seconds\): ([\d.]+)", text)
    if u and s:
        out["cpu_s"] = round(float(u.group(1)) + float(s.group(1)), 2)
    return out


def mtimdp_exe(given: str | None) -> str:
    if given:
        return given
    venv = ROOT / ".venv" / "bin" / "mtimdp"
    return str(venv) if venv.exists() else (shutil.which("mtimdp") or "mtimdp")


def code_state() -> str:
    """The mtimdp code a run used: the commit, and whether mtimdp_cli/ had uncommitted edits."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "mtimdp_cli"], capture_output=True, text=True, cwd=ROOT
        ).stdout.strip()
        return head + (" + uncommitted mtimdp_cli changes" if dirty else "")
    except OSError:
        return "unknown"


def run_one(exe: str, cfg: Path, simulate: bool, timeout: float) -> dict:
    out_dir = Path(tempfile.mkdtemp(prefix=f"aaai23_{cfg.stem}_"))
    time_file = out_dir.parent / f"{out_dir.name}.time"
    cmd = [exe, "run", str(cfg), "--out", str(out_dir), "--json", "--force", "-q"]
    if not simulate:
        cmd.append("--no-simulate")
    rec = {
        "command": " ".join(["mtimdp"] + cmd[1:]),
        "mtimdp_code": code_state(),
        "start_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "load_1min_start": load1(),
    }
    try:
        p = subprocess.run(
            ["/usr/bin/time", "-v", "-o", str(time_file)] + cmd,
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=ROOT,
        )
        rec["exit_status"] = p.returncode
        try:
            rec["result"] = json.loads(p.stdout)
        except ValueError:
            rec["stdout_tail"] = p.stdout[-1500:]
        if p.returncode != 0:
            rec["stderr_tail"] = p.stderr[-1500:]
    except subprocess.TimeoutExpired:
        rec["exit_status"] = None
        rec["stopped"] = f"stopped after {timeout} s"
    rec["load_1min_end"] = load1()
    if time_file.exists():
        rec.update(parse_time_v(time_file.read_text()))
        time_file.unlink()
    shutil.rmtree(out_dir, ignore_errors=True)
    return rec


def fmt(x, spec="{:,}") -> str:
    if x is None:
        return "n/a"
    try:
        return spec.format(x)
    except (ValueError, TypeError):
        return str(x)


def ratio(a, b) -> str:
    if a is None or b in (None, 0):
        return "n/a"
    return f"{a / b:.1f}x"


def table(results: dict, measured: dict) -> str:
    head = (
        "| config | DynAbs run | enabled pairs mtimdp / DynAbs | mean bound mtimdp / DynAbs "
        "(diff) | cells with bound > 0 mtimdp / DynAbs | closed loop mtimdp (violations) / "
        "DynAbs | whole s mtimdp / DynAbs [to PRISM's "
        "answer] (DynAbs/mtimdp) | peak MB mtimdp / DynAbs "
        "(ratio) | load mtimdp / DynAbs |"
    )
    lines = [head, "|" + "---|" * 9]
    for name, rec in results.items():
        key = rec.get("dynabs_key")
        d = measured.get(key, {}) if key else {}
        res = rec.get("result") or {}
        b, s, sim = res.get("build", {}), res.get("solve", {}), res.get("simulation") or {}
        m_pairs, d_pairs = b.get("state_actions"), d.get("enabled_pairs")
        m_mean, d_mean = s.get("mean_lower"), d.get("mean_certified_bound_all_cells")
        diff = f"{m_mean - d_mean:+.4f}" if m_mean is not None and d_mean is not None else "n/a"
        m_pos = s.get("reach_fraction")
        d_pos = (
            d["cells_with_positive_bound"] / d["cells_counted"] if d.get("cells_counted") else None
        )
        if sim.get("certified_mean_rate") is not None:
            m_loop = f"{sim['certified_mean_rate']:.4f} ({sim.get('violations')})"
        elif sim.get("violations") is not None:  # horizon inf: no mean rate is reported
            m_loop = f"{sim.get('violations')} violations of {sim.get('starts')} starts"
        else:
            m_loop = "n/a"
        if sim.get("model"):
            m_loop += f", {sim['model']}"
        fs = (d.get("drone_fraction_safe") or {}).get("by_f", {})
        d_loop = f"f=1: {fs['1.0']:.3f} of cells safe" if "1.0" in fs else "n/a"
        m_wall, d_wall = rec.get("wall_s"), d.get("wall_s")
        if d.get("stopped"):
            d_wall_s = f">{d_wall} (stopped: {d.get('last_stage_reached', '?')})"
        else:
            d_wall_s = f"{fmt(d_wall, '{}')} [{d.get('time_to_prism_result_s', 'n/a')}]"
        m_mem, d_mem = rec.get("peak_rss_mb"), d.get("peak_rss_mb")
        status = "" if rec.get("exit_status") == 0 else f" (mtimdp exit {rec.get('exit_status')})"
        prism_part = f" [{ratio(d.get('time_to_prism_result_s'), m_wall)}]"
        d_load = (d.get("load_1min_start_end") or ["n/a"])[0]
        lines.append(
            f"| {name}{status} | {key or 'none'} | {fmt(m_pairs)} / {fmt(d_pairs)} | "
            f"{fmt(m_mean, '{:.4f}')} / {fmt(d_mean, '{:.4f}')} ({diff}) | "
            f"{fmt(m_pos, '{:.3f}')} / {fmt(d_pos, '{:.3f}')} | {m_loop} / {d_loop} | "
            f"{fmt(m_wall, '{}')} / {d_wall_s} ({ratio(d_wall, m_wall)}"
            f"{'' if d.get('stopped') else prism_part}"
            f"{', at least' if d.get('stopped') else ''}) | "
            f"{fmt(m_mem)} / {fmt(d_mem)} ({ratio(d_mem, m_mem)}) | "
            f"{rec.get('load_1min_start', 'n/a')} / {d_load} |"
        )
    return "\n".join(lines)


def dynabs_table(measured: dict) -> str:
    """DynAbs's runs alone (measured.json), one row per run."""
    lines = [
        "| DynAbs run | cells | enabled pairs | transitions | spec | mean bound (all cells) | "
        "cells with bound > 0 | drone experiment: cells safe at f = 0 / 1 / 2 | whole s "
        "(to PRISM's answer) | CPU s | peak MB | load start / end |",
        "|" + "---|" * 12,
    ]
    for k, d in measured.items():
        fs = (d.get("drone_fraction_safe") or {}).get("by_f", {})
        exp = (
            " / ".join(f"{fs[f]:.3f}" if f in fs else "n/a" for f in ("0.0", "1.0", "2.0"))
            if fs
            else "n/a"
        )
        wall = f"{d.get('wall_s')} ({d.get('time_to_prism_result_s', 'n/a')})"
        if d.get("stopped"):
            wall = (
                f"stopped at {d.get('wall_s')} ({d.get('last_stage_reached', '?')}"
                + (
                    f", {d['enabled_actions_progress']}"
                    if d.get("enabled_actions_progress")
                    else ""
                )
                + ")"
            )
        mean = d.get("mean_certified_bound_all_cells")
        pos = d.get("cells_with_positive_bound")
        m = re.search(r"\[(F\S*)", d.get("spec", ""))
        spec = d.get("spec", "n/a").split(":")[0] + (f" {m.group(1)}" if m else "")
        lines.append(
            f"| {k} | {fmt(d.get('cells'))} | {fmt(d.get('enabled_pairs'))} | "
            f"{fmt(d.get('transitions'))} | {spec} | {fmt(mean, '{:.4f}')} | "
            f"{fmt(pos)} | {exp} | {wall} | {d.get('cpu_s', 'n/a')} | "
            f"{fmt(d.get('peak_rss_mb'))} | {d['load_1min_start_end'][0]} / "
            f"{d['load_1min_start_end'][1]} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*")
    ap.add_argument("--no-simulate", action="store_true")
    ap.add_argument(
        "--save",
        type=Path,
        default=None,
        help="write the mtimdp records here (JSON); with --table-only, read them",
    )
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument("--dynabs-only", action="store_true", help="print DynAbs's runs alone")
    ap.add_argument("--mtimdp", default=None)
    ap.add_argument("--timeout", type=float, default=1800)
    ap.add_argument(
        "--config-dir",
        type=Path,
        default=CONFIGS,
        help="where the NAME.yaml files are (default configs/dynabs_aaai23)",
    )
    a = ap.parse_args(argv)
    measured = json.loads(MEASURED.read_text()) if MEASURED.exists() else {}
    if a.dynabs_only:
        print(dynabs_table(measured))
        return 0
    cfgs = sorted(a.config_dir.glob("*.yaml"))
    if a.names:
        cfgs = [a.config_dir / f"{n}.yaml" for n in a.names]
    if a.table_only:
        if not a.save or not a.save.exists():
            ap.error("--table-only needs --save FILE with earlier results")
        results = json.loads(a.save.read_text())
    else:
        exe = mtimdp_exe(a.mtimdp)
        results = {}
        for cfg in cfgs:
            print(
                f"[{time.strftime('%H:%M:%S')}] mtimdp run {cfg.name} (load {load1()})",
                file=sys.stderr,
                flush=True,
            )
            rec = run_one(exe, cfg, not a.no_simulate, a.timeout)
            rec["dynabs_key"] = dynabs_key(cfg.stem, cfg, measured)
            results[cfg.stem] = rec
            print(
                f"  exit {rec.get('exit_status')}, {rec.get('wall_s')} s, "
                f"{rec.get('peak_rss_mb')} MB",
                file=sys.stderr,
                flush=True,
            )
            if a.save:
                a.save.write_text(json.dumps(results, indent=2) + "\n")
    for name, rec in results.items():  # measured.json may have grown since the runs
        cfg = a.config_dir / f"{name}.yaml"
        if cfg.exists():
            rec["dynabs_key"] = dynabs_key(name, cfg, measured)
    print(table(results, measured))
    return 0 if all(r.get("exit_status") == 0 for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
