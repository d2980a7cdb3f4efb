"""Collect one DynAbs run's figures (run_dynabs.sh calls this after each run) into measured.json.

Reads what DynAbs wrote: the explicit PRISM model (Abstraction_interval.tra / .lab), PRISM's
result vector (PRISM_interval_vector.csv), the drone's fraction_safe_parametric=*.csv, the run
log (DynAbs's stage times), and /usr/bin/time -v's report. Standard library only, so any python
runs it.
"""

import argparse
import calendar
import csv
import glob
import json
import os
import re
import time


def parse_time_file(path):
    out = {}
    if not os.path.exists(path):
        return out
    text = open(path).read()
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", text)
    if m:
        parts = [float(p) for p in m.group(1).split(":")]
        wall = 0.0
        for p in parts:
            wall = wall * 60 + p
        out["wall_s"] = round(wall, 1)
    u = re.search(r"User time \(seconds\): ([\d.]+)", text)
    s = re.search(r"System time \(seconds\): ([\d.]+)", text)
    if u and s:
        out["cpu_s"] = round(float(u.group(1)) + float(s.group(1)), 1)
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    if m:
        out["peak_rss_mb"] = round(int(m.group(1)) / 1024)
    m = re.search(r"Exit status: (\d+)", text)
    if m:
        out["time_exit_status"] = int(m.group(1))
    return out


def parse_log(path):
    out = {}
    if not os.path.exists(path):
        return out
    text = open(path, errors="replace").read()
    # DynAbs's printed stage times (tocDiff); the enabled-actions one is reset inside its loop
    # (core/abstraction_parameter.py:161), so they under-count: see time_to_* below instead
    stages = {
        "time_enabled_actions_s": r"Enabled actions define - time: ([\d.]+)",
        "time_probabilities_s": r"Transition probabilities calculated - time: ([\d.]+)",
        "time_mdp_written_s": r"MDP created - time: ([\d.]+)",
        "time_prism_s": r"MDP solved in ([\d.]+)",
    }
    for key, pat in stages.items():
        m = re.search(pat, text)
        if m:
            out[key] = round(float(m.group(1)), 2)
    m = re.search(r"(\d+) actions enabled", text)
    if m:
        out["actions_enabled_somewhere"] = int(m.group(1))
    m = re.search(r"Number of actions \(target points\): (\d+)", text)
    if m:
        out["actions_total"] = int(m.group(1))
    m = re.search(r"Number of regions: (\d+)", text)
    if m:
        out["cells"] = int(m.group(1))
    m = re.search(r"Result: ([\d.Ee+-]+)", text)
    if m:
        out["prism_result_init"] = float(m.group(1))
    m = re.search(r"Time for model checking: ([\d.]+) seconds", text)
    if m:
        out["prism_model_checking_s"] = float(m.group(1))
    stages_seen = [
        label
        for marker, label in (
            ("Computing partition of the state space", "partition"),
            ("Defining backward reachable sets", "backward reachable sets"),
            ("Defining target points", "target points"),
            ("Computing set of enabled actions", "enabled actions"),
            ("Compose enabled actions", "composing enabled actions"),
            ("Computing transition probabilities", "transition probabilities"),
            ("Export abstraction as PRISM model", "writing the PRISM model"),
            ("Starting PRISM", "PRISM"),
            ("Monte Carlo simulations to determine controller safety", "drone experiment"),
            ("APPLICATION FINISHED", "finished"),
        )
        if marker in text
    ]
    if stages_seen:
        out["last_stage_reached"] = stages_seen[-1]
    if out.get("last_stage_reached") == "enabled actions":
        # get_enabled_actions prints every 39th action (print_every=39)
        out["enabled_actions_progress"] = (
            f"about {39 * text.count('Action to ')} of {out.get('actions_total', '?')} actions done"
        )
    if "Traceback" in text:
        out["error"] = text[text.rfind("Traceback") :][-1500:]
    return out


def parse_outputs(outdir):
    out = {}
    cases = sorted(glob.glob(os.path.join(outdir, "N=*_0")))
    if not cases:
        return out
    case = cases[0]
    tra = os.path.join(case, "Abstraction_interval.tra")
    if os.path.exists(tra):
        with open(tra) as f:
            header = f.readline().split()
            out["prism_states"], out["prism_choices"], out["transitions"] = map(int, header)
            pairs = set()
            for line in f:
                p = line.split()
                if len(p) == 5 and p[4].startswith("a_"):
                    pairs.add((p[0], p[1], p[4]))
        out["enabled_pairs"] = len(pairs)
        out["_pair_labels"] = [lab for _, _, lab in pairs]
    lab = os.path.join(case, "Abstraction_interval.lab")
    goal = set()
    if os.path.exists(lab):
        with open(lab) as f:
            f.readline()
            for line in f:
                s, labels = line.split(":")
                if int(s) >= 3 and "2" in labels.split():
                    goal.add(int(s) - 3)
        out["goal_cells"] = len(goal)
    vec = os.path.join(case, "PRISM_interval_vector.csv")
    if os.path.exists(vec):
        vals = [float(r[0]) for r in csv.reader(open(vec)) if r]
        cells = vals[3:]  # the first three rows are DynAbs's absorbing/deadlock/goal states
        out["_raw_vector_cells"] = cells
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--name", required=True)
    ap.add_argument("--command", required=True)
    ap.add_argument("--commit", required=True)
    ap.add_argument("--rc", type=int, required=True)
    ap.add_argument("--timeout", type=int, required=True)
    ap.add_argument("--start", required=True)
    ap.add_argument("--load", nargs=2, type=float, required=True)
    ap.add_argument("--time-file", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--outdir", default="")
    ap.add_argument("--output-root", default="", help="DynAbs's output/ folder")
    ap.add_argument("--json", required=True)
    a = ap.parse_args()

    rec = {
        "command": a.command,
        "dynabs_commit": a.commit,
        "start_utc": a.start,
        "load_1min_start_end": a.load,
        "exit_status": a.rc,
    }
    if a.rc in (124, 130, 137) or (
        a.rc != 0 and "timed out" in open(a.log, errors="replace").read()
    ):
        rec["stopped"] = f"stopped by run_dynabs.sh after {a.timeout} s (TIMEOUT)"
    rec.update(parse_time_file(a.time_file))
    if rec.get("stopped") and "wall_s" not in rec:
        rec["wall_s"] = float(a.timeout)
        rec["wall_s_note"] = (
            "at least: stopped at the cap; SIGINT did not end it within 30 s, so "
            "timeout's SIGKILL ended /usr/bin/time too (no peak memory)"
        )
    log = parse_log(a.log)
    rec.update(log)
    # The run's own output folder: Ab_<model>_<the datetime DynAbs prints at its start>
    # (core/preprocessing/master_classes.py:154-160); the folder passed in is only a fallback
    # (with two runs of one model at a time, the newest folder may be the other run's).
    lt = open(a.log, errors="replace").read() if os.path.exists(a.log) else ""
    m = re.search(r"PROGRAM STARTED AT \n(\S+)", lt)
    mm = re.search(r"--model (\S+)", a.command)
    if m and mm:
        root = a.output_root or (os.path.dirname(a.outdir.rstrip("/")) if a.outdir else "")
        guess = os.path.join(root, f"Ab_{mm.group(1)}_{m.group(1)}")
        if os.path.isdir(guess):
            a.outdir = guess
    if a.outdir:
        rec["dynabs_output_dir"] = a.outdir
        o = parse_outputs(a.outdir)
        cells = o.pop("_raw_vector_cells", None)
        labels = o.pop("_pair_labels", [])
        if "--model drone" in a.command and log.get("actions_total"):
            # the drone's one extra action (targets.extra, the point (11, 0)) is the last index
            extra = f"a_{log['actions_total'] - 1}"
            rec["enabled_pairs_of_extra_action"] = sum(1 for lab in labels if lab == extra)
        # Seconds from the start to DynAbs's files (by mtime): the abstraction written (.tra) and
        # PRISM's answer (vector); what follows is result export (and the drone's experiment).
        t0 = calendar.timegm(time.strptime(a.start, "%Y-%m-%dT%H:%M:%SZ"))
        for key, pat in (
            ("time_to_model_written_s", "Abstraction_interval.tra"),
            ("time_to_prism_result_s", "PRISM_interval_vector.csv"),
        ):
            f = glob.glob(os.path.join(a.outdir, "N=*_0", pat))
            if f:
                rec[key] = round(os.path.getmtime(f[0]) - t0, 1)
        rec.update(o)
        if cells is not None:
            # DynAbs's loadPRISMresults: for 'avoid' specs the certified safety bound is 1 - the
            # vector (PRISM computes Pminmax of reaching "failed").
            spec_avoid = (
                "--model building_temp" in a.command or "--model anaesthesia_delivery" in a.command
            )
            bounds = [1 - v for v in cells] if spec_avoid else cells
            tb = re.search(r"--timebound (\d+)", a.command)
            bound = f"F<={tb.group(1)}" if tb else "F"
            rec["spec"] = (
                (f'avoid: Pminmax=? [{bound} "failed"], reported 1 - value (stay in the partition)')
                if spec_avoid
                else f'reachavoid: Pmaxmin=? [{bound} "reached"]'
            )
            rec["spec"] += "" if tb else " (unbounded)"
            rec["mean_certified_bound_all_cells"] = round(sum(bounds) / len(bounds), 6)
            rec["cells_with_positive_bound"] = sum(1 for b in bounds if b > 0)
            rec["cells_counted"] = len(bounds)
            goal = set()
            lab = glob.glob(os.path.join(a.outdir, "N=*_0", "Abstraction_interval.lab"))
            if lab:
                for line in open(lab[0]).read().splitlines()[1:]:
                    s, labels = line.split(":")
                    if int(s) >= 3 and "2" in labels.split():
                        goal.add(int(s) - 3)
            nongoal = [b for i, b in enumerate(bounds) if i not in goal]
            if goal and nongoal:
                rec["mean_certified_bound_nongoal_cells"] = round(sum(nongoal) / len(nongoal), 6)
        fs = glob.glob(os.path.join(a.outdir, "fraction_safe_parametric=*.csv"))
        fs = [f for f in fs if not f.endswith("_stats.csv")]
        if fs:
            rows = list(csv.reader(open(fs[0], encoding="utf-8-sig"), delimiter=";"))
            rec["drone_fraction_safe"] = {
                "what": "DynAbs's harmonic_oscillator experiment: per deviation factor f (spring "
                "= nom + f (max - nom), mass = nom + f (min - nom)), the fraction of cells "
                "whose empirical reach rate (drone_mc_iter runs from a uniform random "
                "start in the cell, at most 100 steps) is >= the certified bound",
                "file": os.path.basename(fs[0]),
                "by_f": {r[0]: float(r[1]) for r in rows[1:] if len(r) > 1 and r[1] != ""},
            }
    try:
        data = json.load(open(a.json))
    except (FileNotFoundError, ValueError):
        data = {}
    data[a.name] = rec
    with open(a.json, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")
    print(json.dumps({k: v for k, v in rec.items() if k not in ("error",)}, indent=None)[:600])


if __name__ == "__main__":
    main()
