"""Write configs/dynabs_aaai23/*.yaml: DynAbs's AAAI23 suite in mtimdp's config format.

Every number is recomputed here with numpy from the physical parameters that DynAbs's model
files state (see benchmarks/dynabs_aaai23/FACTS.md for each fact and its source); no DynAbs code
is used or copied.

    python -m benchmarks.dynabs_aaai23.make_configs [--check]

--check: do not write, exit 1 if a shipped config differs from what this script makes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "configs" / "dynabs_aaai23"

N_SAMPLES = 20000  # run_experiments_AAAI23.sh: --noise_samples 20000 (every run)
BETA = 1e-8  # argument_parser.py: --confidence default 1e-8 (the script passes none)
NOISE_SEED = 1  # RunFile.py: np.random.seed(1)

# ---------------------------------------------------------------- drone (AAAI23_models.drone)
DRONE_TAU = 1.0
DRONE_DAMPING = 0.05  # the 0.05 / mass in A[1, 1]
DRONE_PARAMS = {  # (spring min, nom, max), (mass min, nom, max)
    False: ((0.0, 0.0, 0.0), (0.75, 1.00, 1.25)),
    True: ((0.40, 0.50, 0.60), (0.80, 1.00, 1.20)),
}


def drone_A(mass: float, spring: float, tau: float = DRONE_TAU) -> np.ndarray:
    """Longitudinal drone: x+ = x + tau v; v+ = v - tau (k/m) x - tau (c/m) v + (tau/m) u."""
    return np.array([[1.0, tau], [-tau * spring / mass, 1.0 - tau * DRONE_DAMPING / mass]])


def drone_B(mass: float, tau: float = DRONE_TAU) -> np.ndarray:
    return np.array([[tau**2 / (2 * mass)], [tau / mass]])


# --------------------------------------------- building_temp (AAAI23_models.building_temp, BAS)
BAS = dict(
    Cz=51.5203,  # Zone1 Cz, thermal capacitance of the zone
    Rn=5.4176,  # Zone1 Rn, resistance of the walls to the neighbouring zone
    Twss=18.0,  # Zone1 Twss, walls' steady-state temperature [deg C]
    m=10 / 60,  # Zone1 m, fixed mass of supply air [m3/min]
    Cpa=1204 / 1e3,  # Materials air Cpa
    Prad=800 / 1000,  # Radiator Zone1 Prad, rated output power [kW]
    alpha1=-0.02399,  # Radiator alpha1
    alpha2=0.0250,  # Radiator alpha2
    k0=0.0193,  # Radiator k0
    k1=8.900e-04,  # Radiator k1
    w=5 / 60,  # Radiator w_r, nominal water flow [m3/min]
    Tswb=55.0,  # boiler supply temperature used by the AAAI23 model (not BAS's 75)
    sigma_zone=0.02,  # Zone1 Tz sigma
    sigma_rad=0.1,  # Radiator rw sigma
)
BLD_TAU = 20.0  # minutes
BLD_PRAD_FACTORS = (0.8, 1.2)  # parameter uncertainty: radiator power x 0.8 and x 1.2
BLD_MAX_TEMP_DIFF = 5.0  # Q_uncertain: +- infl * 5 on the zone temperature
BLD_RUNS = [  # run_experiments_AAAI23.sh lines 15-19 and 23-27
    ((15, 25), ((-0.2, 0.2), (-0.5, 0.5))),
    ((25, 35), ((-0.1, 0.1), (-0.3, 0.3))),
    ((35, 45), ((-0.1, 0.1), (-0.3, 0.3))),
    ((50, 70), ((-0.05, 0.05), (-0.15, 0.15))),
    ((70, 100), ((-0.05, 0.05), (-0.15, 0.15))),
]


def building_cont(f_prad: float = 1.0):
    p = BAS
    prad = f_prad * p["Prad"]
    a00 = -(1 / (p["Rn"] * p["Cz"])) - prad * p["alpha2"] / p["Cz"] - p["m"] * p["Cpa"] / p["Cz"]
    A_c = np.array([[a00, prad * p["alpha2"] / p["Cz"]], [p["k1"], -(p["k0"] * p["w"]) - p["k1"]]])
    B_c = np.array([[p["m"] * p["Cpa"] / p["Cz"]], [0.0]])
    W_c = np.array(
        [p["Twss"] / (p["Rn"] * p["Cz"]) + p["alpha1"] / p["Cz"], p["k0"] * p["w"] * p["Tswb"]]
    )
    return A_c, B_c, W_c


def building_model(f_prad: float = 1.0):
    """Forward Euler with tau = 20 min: A = I + tau A_c, B = tau B_c, q = tau W_c."""
    A_c, B_c, W_c = building_cont(f_prad)
    return np.eye(2) + BLD_TAU * A_c, BLD_TAU * B_c, BLD_TAU * W_c


def building_q_uncertain() -> np.ndarray:
    infl = BLD_TAU / (BAS["Rn"] * BAS["Cz"] * 4)
    return np.array([infl * BLD_MAX_TEMP_DIFF, 0.0])


def building_cov() -> np.ndarray:
    return np.diag([BAS["sigma_zone"], BAS["sigma_rad"]]) * 0.1


# ------------------------------------------------ anaesthesia_delivery (AAAI23_models, tau = 1)
ANA_A = np.array([[0.8192, 0.03412, 0.01265], [0.01646, 0.9822, 0.0001], [0.0009, 0.00002, 0.9989]])
ANA_B = np.array([[0.01883], [0.005], [0.003]])
ANA_TAU = 1.0


def anaesthesia_model():
    A = np.eye(3) + ANA_TAU * (ANA_A - np.eye(3))
    return A, ANA_TAU * ANA_B


# ----------------------------------------------------------------------------- YAML writing
def num(x: float) -> str:
    x = float(x)
    if x == 0:
        return "0"
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    r = repr(x)
    if "e" in r and "." not in r.split("e")[0]:  # YAML 1.1 (PyYAML) reads 1e-07 as a string
        m, e = r.split("e")
        r = f"{m}.0e{e}"
    return r


def vec(v) -> str:
    return "[" + ", ".join(num(x) for x in np.ravel(v)) + "]"


def mat(M, indent: int) -> str:
    pad = " " * indent
    return "\n".join(f"{pad}- {vec(row)}" for row in np.atleast_2d(M))


def yaml_config(c: dict) -> str:
    lines = [f"# {h}" if h else "#" for h in c["header"]]
    lines += [f"name: {c['name']}", "seed: 0", f"horizon: {c['horizon']}", "method: stp", "system:"]
    lines += ["  A:", mat(c["A"], 4), "  B:", mat(c["B"], 4)]
    if c.get("q") is not None:
        lines.append(f"  q: {vec(c['q'])}")
    lines.append("  lump: 1   # DynAbs's lump = 1: no lumping (the model is under-actuated)")
    lines.append("  state_names: [" + ", ".join(f'"{s}"' for s in c["state_names"]) + "]")
    if c.get("models"):
        lines.append("  models:   # vertex models (DynAbs's A_set / B_set); omitted = nominal")
        for vm in c["models"]:
            lines.append(f"    # {vm['comment']}")
            first = True
            for key in ("A", "B", "q"):
                if key in vm:
                    lead = "    - " if first else "      "
                    lines.append(f"{lead}{key}:")
                    lines.append(mat(vm[key], 8) if key != "q" else f"        {vec(vm[key])}")
                    first = False
    if c.get("q_uncertain") is not None:
        lo, hi = c["q_uncertain"]
        lines.append(
            f"  q_uncertain: {{lower: {vec(lo)}, upper: {vec(hi)}}}   "
            "# DynAbs's Q_uncertain min / max"
        )
    lines.append(
        f"  target_size: {vec(c['target_size'])}   # full width per axis of DynAbs's "
        "target set (target_set_size)"
    )
    lines += [
        "domain:",
        f"  lower: {vec(c['lower'])}",
        f"  upper: {vec(c['upper'])}",
        "partition:",
        f"  cells: {vec(c['cells'])}",
        "inputs:",
        f"  lower: {vec(c['u_lower'])}",
        f"  upper: {vec(c['u_upper'])}",
    ]
    if c.get("goal"):
        lines.append("goal:")
        for lo, hi in c["goal"]:
            lines.append(f"  - {{lower: {vec(lo)}, upper: {vec(hi)}}}")
    lines.append(
        "unsafe: []   # DynAbs: critical = None; leaving the partition is the failure (the sink)"
    )
    lines += [
        "noise:",
        "  generator: gaussian",
        f"  mean: {vec(np.zeros(len(c['lower'])))}",
        "  cov:",
        mat(c["cov"], 4),
        f"  count: {N_SAMPLES}",
        f"  seed: {NOISE_SEED}",
        "confidence:",
        f"  beta: {num(BETA)}   # DynAbs's --confidence default (per interval)",
        "labelling:",
        "  goal: inner",
        "spec:",
        f"  type: {c['spec']}",
    ]
    lines += ["simulate:", f"  model: {c['sim_model']}"] + [
        f"  {k}: {v}" for k, v in c["simulate"].items()
    ]
    return "\n".join(lines) + "\n"


def drone_configs() -> list[dict]:
    out = []
    for spring in (False, True):
        (k_min, k_nom, k_max), (m_min, m_nom, m_max) = DRONE_PARAMS[spring]
        for par in (False, True):
            name = "drone" + ("_spring" if spring else "") + ("_par" if par else "")
            flags = (" --drone_spring" if spring else "") + (
                " --drone_par_uncertainty" if par else ""
            )
            c = dict(
                name=f"dynabs_aaai23_{name}",
                file=name,
                A=drone_A(m_nom, k_nom),
                B=drone_B(m_nom),
                q=None,
                state_names=["position [m]", "velocity [m/s]"],
                target_size=[2.4, 2.4],
                lower=[-10, -10],
                upper=[14, 10],
                cells=[24, 20],
                u_lower=[-5],
                u_upper=[5],
                goal=[([8, -10], [14, 10])],
                cov=np.diag([1e-7, 1e-7]),
                spec="reach_avoid",
                horizon="inf",
                # vertex:I = system.models[I]; the vertex (m_min, k_max) is DynAbs's f = 1 true
                # model of its drone experiment (plotting/harmonic_oscillator.py:290-298)
                sim_model=("vertex:1" if spring else "vertex:0") if par else "nominal",
                simulate=dict(starts="centres", runs=100),
            )
            if par:
                verts = [(m_min, k_min), (m_min, k_max), (m_max, k_min), (m_max, k_max)]
                uniq = list(dict.fromkeys(verts))
                c["models"] = [
                    dict(comment=f"mass {m}, spring {k}", A=drone_A(m, k), B=drone_B(m))
                    for m, k in uniq
                ]
            kind = ("with" if spring else "without") + " the spring"
            unc = (
                (
                    f"mass in [{m_min}, {m_max}]"
                    + (f", spring in [{k_min}, {k_max}]" if spring else "")
                    + " as vertex models"
                )
                if par
                else "no parameter uncertainty (nominal model known)"
            )
            c["header"] = [
                f"DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `drone`{flags}:",
                f"the longitudinal drone {kind}, {unc}.",
                "Sources (benchmarks/dynabs_aaai23/FACTS.md):",
                "models/AAAI23_models.py class drone (tau = 1, set_A / set_B, w_cov), models/",
                "AAAI23_specifications.py drone_spec "
                "(partition, targets, goal, u limits, target set",
                "size), run_experiments_AAAI23.sh lines 8-11 "
                "(20000 samples; no --timebound: DynAbs",
                'runs the unbounded property F "reached"; '
                'drone_spec\'s end_time = 12 is not used).',
                f"Nominal model mass {m_nom}, spring {k_nom}: "
                "A = [[1, tau], [-tau k/m, 1 - tau 0.05/m]],",
                "B = [[tau^2/(2m)], [tau/m]]; numbers recomputed with numpy.",
                "Not carried over: DynAbs's extra action to the point (11, 0) with target set",
                "[-1.5, 1.5] x [-6, 6] (targets.extra; no config key), and its sample clustering",
                "(radius 0.01: with covariance 1e-7 I all 20000 samples fall in one cluster).",
                "Goal [8, 14] x [-14, 14] is clipped to the partition's velocity range [-10, 10].",
            ]
            if par and not spring:
                c["header"].append(
                    "DynAbs lists 4 vertex models (mass min/max x spring min/max); "
                    "with spring 0 they are 2 distinct ones, written once each."
                )
            out.append(c)
    return out


def building_configs() -> list[dict]:
    out = []
    A, B, q = building_model()
    qu = building_q_uncertain()
    for par in (False, True):
        for (nx, ny), ts in BLD_RUNS:
            name = f"building{'_par' if par else ''}_{nx}x{ny}"
            size = [hi - lo for lo, hi in ts]
            c = dict(
                name=f"dynabs_aaai23_{name}",
                file=name,
                A=A,
                B=B,
                q=q,
                state_names=["zone temperature [°C]", "radiator temperature [°C]"],
                target_size=size,
                lower=[18.5, 39],
                upper=[23.5, 46],
                cells=[nx, ny],
                u_lower=[15],
                u_upper=[30],
                goal=None,
                cov=building_cov(),
                spec="safety",
                horizon=15,
                sim_model="random" if par else "nominal",
                simulate=dict(starts=200, runs=1000),
            )
            if par:
                c["models"] = []
                for f in BLD_PRAD_FACTORS:
                    Af, _, _ = building_model(f)
                    c["models"].append(
                        dict(comment=f"radiator power x {f} (B and q nominal)", A=Af)
                    )
                c["q_uncertain"] = (-qu, qu)
            line = {(15, 25): 15, (25, 35): 16, (35, 45): 17, (50, 70): 18, (70, 100): 19}[(nx, ny)]
            if par:
                line += 8
            tsz = "[[" + "], [".join(f"{lo}, {hi}" for lo, hi in ts) + "]]"
            c["header"] = [
                "DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `building_temp`",
                f"{nx} x {ny}{', with parameter uncertainty' if par else ''}: a",
                "one-zone building (zone and radiator temperature, supply-air temperature input).",
                "Sources (benchmarks/dynabs_aaai23/FACTS.md): models/AAAI23_models.py class",
                "building_temp (Forward Euler, tau = 20 min, of the BAS one-zone model with the",
                "parameters of core/BAS/parameters.py and boiler temperature 55; w_cov = 0.1 diag(",
                "Tz sigma, rw sigma)), models/AAAI23_specifications.py building_temp_spec",
                f"(partition, u limits), run_experiments_AAAI23.sh line {line} (--bld_partition",
                f"[{nx},{ny}] --bld_target_size {tsz}{' --bld_par_uncertainty' if par else ''},",
                "20000 samples). Spec: DynAbs's 'avoid' with no critical set = stay in the",
                "partition. Horizon 15 = building_temp_spec's end_time: the script passes no",
                '--timebound, so DynAbs checks the unbounded '
                'F "failed", which certifies 0 in every',
                "cell (measured); DynAbs was also run with --timebound 15 (run *_T15 in",
                "benchmarks/dynabs_aaai23/measured.json). Target points: every cell centre.",
            ]
            if par:
                c["header"] += [
                    "Uncertainty: radiator power Prad x 0.8 "
                    "and x 1.2 (A_set; B_set = B twice), and",
                    "Q_uncertain = +- (tau / (4 Rn Cz)) * 5 on the zone temperature.",
                ]
            out.append(c)
    return out


def anaesthesia_configs() -> list[dict]:
    A, B = anaesthesia_model()
    lower, upper, cells = np.array([1.0, 0, 0]), np.array([6.0, 10, 10]), np.array([25, 40, 40])
    width = (upper - lower) / cells
    c = dict(
        name="dynabs_aaai23_anaesthesia_25x40x40",
        file="anaesthesia_25x40x40",
        A=A,
        B=B,
        q=None,
        state_names=[
            "compartment 1 concentration [model units]",
            "compartment 2 concentration [model units]",
            "compartment 3 concentration [model units]",
        ],
        target_size=[round(float(x), 12) for x in 2.8 * width],
        lower=list(lower),
        upper=list(upper),
        cells=list(cells),
        u_lower=[-10],
        u_upper=[40],
        goal=None,
        cov=np.eye(3) * 1e-3,
        spec="safety",
        horizon=20,
        sim_model="nominal",
        simulate=dict(starts=200, runs=1000),
    )
    c["header"] = [
        "DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `anaesthesia_delivery` 25 x 40",
        "x 40: three-compartment drug concentration model, one infusion input. Sources",
        "(benchmarks/dynabs_aaai23/FACTS.md): models/AAAI23_models.py class anaesthesia_delivery",
        "(A, B as given, tau = 1: A = I + tau (A - I), B = tau B; w_cov = 1e-3 I), models/",
        "AAAI23_specifications.py anaesthesia_delivery_spec (partition, u limits, target set",
        "size +- 1.4 cell widths), run_experiments_AAAI23.sh line 31 (--drug_partition",
        "[25,40,40], 20000 samples). Spec: 'avoid' with no critical set = stay in the partition.",
        "Horizon 20 = the spec's end_time (the script passes no --timebound: unbounded, which",
        "certifies 0; DynAbs also run with --timebound 20, run anaesthesia_25x40x40_T20 in",
        "benchmarks/dynabs_aaai23/measured.json). No parameter uncertainty.",
        "Not carried over: DynAbs puts target points only at the centres of the inner",
        "23 x 38 x 38 cells (targets.boundary = partition +- 1.5 widths, number - 2); here every",
        "cell centre is a reference point.",
    ]
    return [c]


def all_configs() -> list[dict]:
    return drone_configs() + building_configs() + anaesthesia_configs()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    bad = 0
    for c in all_configs():
        path = OUT / f"{c['file']}.yaml"
        text = yaml_config(c)
        if a.check:
            if not path.exists() or path.read_text() != text:
                print(f"differs: {path}")
                bad += 1
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
