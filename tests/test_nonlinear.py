"""Nonlinear drift: the parser refuses everything outside its grammar (and never runs the text),
interval arithmetic contains the exact result (checked with mpmath and exact rationals on
adversarial inputs), cell enclosures contain dense samples of f, and the closed loops of the
nonlinear configs run the true f without a violated bound."""

from __future__ import annotations

import itertools
from fractions import Fraction
from pathlib import Path

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli.config import load_config, parse_config, read_config_file
from mtimdp_cli.errors import ConfigError
from mtimdp_cli.expressions import ExpressionError, enclose, evaluate, parse
from mtimdp_cli.interval_arith import Interval
from mtimdp_cli.nonlinear import residual_boxes

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs" / "nonlinear").glob("*.yaml"))
mpmath.mp.dps = 50


def mp_value(e, x):
    """The expression tree at one point in 50-digit arithmetic (an independent evaluator)."""
    if e.op == "const":
        return mpmath.mpf(e.value)
    if e.op == "var":
        return mpmath.mpf(float(x[e.var]))
    a = [mp_value(s, x) for s in e.args]
    ops = {"neg": lambda: -a[0], "pow": lambda: a[0] ** int(e.value),
           "add": lambda: a[0] + a[1], "sub": lambda: a[0] - a[1], "mul": lambda: a[0] * a[1],
           "div": lambda: a[0] / a[1], "sin": lambda: mpmath.sin(a[0]),
           "cos": lambda: mpmath.cos(a[0]), "exp": lambda: mpmath.exp(a[0]),
           "log": lambda: mpmath.log(a[0]), "sqrt": lambda: mpmath.sqrt(a[0]),
           "tanh": lambda: mpmath.tanh(a[0]), "abs": lambda: abs(a[0])}
    return ops[e.op]()


def inside(v, lo, hi):
    return mpmath.mpf(float(lo)) <= v <= mpmath.mpf(float(hi))


# -- the parser ----------------------------------------------------------------------------------
REFUSED = [
    ("__import__('os').system('touch /tmp/mtimdp_pwned')", "unknown function \"__import__"),
    ("open('/tmp/mtimdp_pwned', 'w')", "unknown function 'open'"),
    ("x1.real", "Attribute 'x1.real' is not allowed"),
    ("(lambda: 1)()", "unknown function 'lambda: 1'"),
    ("x1 if x2 else 0", "IfExp 'x1 if x2 else 0' is not allowed"),
    ("x1 < x2", "Compare 'x1 < x2' is not allowed"),
    ("x3 + 1", "unknown name 'x3' (known: x1..x2, g, e, pi)"),
    ("y + 1", "unknown name 'y'"),
    ("sin(x1, x2)", "unknown function 'sin' (known: sin, cos, exp, log, sqrt, tanh, abs, each "
     "of one argument)"),
    ("x1 ** 0.5", "'**' needs a whole exponent 0..16 (got '0.5')"),
    ("x1 ** -1", "'**' needs a whole exponent 0..16 (got '-1')"),
    ("x1 ** x2", "'**' needs a whole exponent 0..16 (got 'x2')"),
    ("x1 +", "not an expression (invalid syntax)"),
    ("", "expected an expression (a non-empty string)"),
    ("[x1]", "List '[x1]' is not allowed"),
    ("'x1'", "Constant \"'x1'\" is not allowed"),
    ("sin(" * 60 + "x1" + ")" * 60, "nested more than 50 levels"),
    ("-" * 60 + "x1", "nested more than 50 levels"),
    ("x1 + " * 500 + "x1", "expected at most 2000 characters"),
]


@pytest.mark.parametrize("text,message", REFUSED, ids=[r[1][:30] for r in REFUSED])
def test_the_parser_refuses_text_outside_the_grammar_and_never_runs_it(text, message):
    with pytest.raises(ExpressionError) as info:
        parse(text, 2, {"g": 9.81})
    assert message in str(info.value)
    assert not Path("/tmp/mtimdp_pwned").exists()


def test_a_parsed_expression_evaluates_like_the_formula():
    e = parse("x1 + tau * ((g / l) * sin(x1) - b / (m * l**2) * x2) + exp(-x2) ** 2 - abs(x1)",
              2, {"tau": 0.05, "g": 9.81, "l": 1.0, "m": 2.0, "b": 0.1})
    x = np.array([[0.3, -0.7], [-1.2, 2.0]])
    want = x[:, 0] + 0.05 * (9.81 * np.sin(x[:, 0]) - 0.1 / 2.0 * x[:, 1]) + \
        np.exp(-x[:, 1]) ** 2 - np.abs(x[:, 0])
    assert np.allclose(evaluate(e, x), want, rtol=1e-15, atol=0)


# -- outward rounding ----------------------------------------------------------------------------
def test_sums_products_and_quotients_contain_the_exact_result_of_their_float_ends():
    rng = np.random.default_rng(0)
    a = rng.normal(size=2000) * 10.0 ** rng.integers(-8, 8, 2000)
    b = rng.normal(size=2000) * 10.0 ** rng.integers(-8, 8, 2000)
    A, B = Interval.point(a), Interval.point(b)
    for op, exact in (("__add__", lambda p, q: p + q), ("__sub__", lambda p, q: p - q),
                      ("__mul__", lambda p, q: p * q), ("__truediv__", lambda p, q: p / q)):
        out = getattr(A, op)(B)
        for i in range(0, 2000, 7):
            v = exact(Fraction(float(a[i])), Fraction(float(b[i])))
            assert Fraction(float(out.lo[i])) <= v <= Fraction(float(out.hi[i])), (op, i)
    s = Interval.point(np.array([0.1])) + Interval.point(np.array([0.2]))
    assert Fraction(s.lo[0]) <= Fraction(0.1) + Fraction(0.2) <= Fraction(s.hi[0])
    assert s.lo[0] < 0.30000000000000004 and s.hi[0] > 0.3


ADVERSARIAL = [np.pi / 2, -np.pi / 2, np.pi, 2 * np.pi, 1e6 * np.pi, 1e15, 7.0e22, 1e-300,
               -1e-300, 0.0, 709.78, -745.0, 1e-8, 355.0, 52163.0]


@pytest.mark.parametrize("fn", ["sin", "cos", "exp", "tanh"])
def test_library_functions_contain_the_multiprecision_value_on_adversarial_points(fn):
    pts = np.array(ADVERSARIAL + [np.nextafter(v, np.inf) for v in ADVERSARIAL])
    if fn == "exp":
        pts = pts[np.abs(pts) < 700]
    out = getattr(Interval.point(pts), fn)()
    for p, lo, hi in zip(pts, out.lo, out.hi):
        assert inside(getattr(mpmath, fn)(mpmath.mpf(float(p))), lo, hi), (fn, p)


def test_sine_and_cosine_find_their_extrema_inside_an_interval():
    half_pi = np.pi / 2  # the float below pi / 2: the maximum lies just above it
    out = Interval(np.array([half_pi - 1e-9, half_pi, 0.1, 3 * np.pi - 1e-9]),
                   np.array([half_pi + 1e-9, np.nextafter(half_pi, 4), 0.2, 3 * np.pi + 1e-9]))
    s, c = out.sin(), out.cos()
    assert s.hi[0] == 1.0 and s.hi[1] == 1.0
    assert c.lo[3] == -1.0
    assert s.lo[2] <= np.sin(0.1) and s.hi[2] >= np.sin(0.2) and s.hi[2] < 1
    wide = Interval(np.array([-100.0]), np.array([100.0])).sin()
    assert wide.lo[0] == -1 and wide.hi[0] == 1


def test_even_powers_and_abs_keep_the_sign_information():
    x = Interval(np.array([-1.0, 2.0, -3.0]), np.array([1.0, 3.0, -2.0]))
    sq = x.power(2)
    assert sq.lo[0] == 0.0 and sq.hi[0] >= 1.0
    assert sq.lo[1] <= 4.0 <= sq.hi[1] and sq.lo[1] > 3.99
    assert sq.lo[2] <= 4.0 and sq.hi[2] >= 9.0
    assert np.array_equal(x.abs().lo, [0.0, 2.0, 2.0])
    with pytest.raises(ZeroDivisionError):
        Interval.point(np.array([1.0])) / x
    with pytest.raises(ValueError):
        x.sqrt()


FORMULAS = ["x1 + 0.05 * x2", "x2 + 0.05 * (9.81 * sin(x1) - 0.1 * x2)",
            "x2 + 0.1 * ((1 - x1**2) * x2 - x1)", "cos(x1) * exp(-x2) - tanh(3 * x1 * x2)",
            "sqrt(abs(x1) + 1) / (2 + sin(x2))", "log(x1**2 + 1) - x1**3 / 7"]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, len(FORMULAS) - 1), st.floats(-3, 3), st.floats(-3, 3),
       st.floats(1e-6, 2.0), st.floats(1e-6, 2.0))
def test_enclosures_contain_the_exact_value_at_every_sampled_point_of_a_box(k, x, y, wx, wy):
    e = parse(FORMULAS[k], 2, {})
    lo, hi = np.array([[x, y]]), np.array([[x + wx, y + wy]])
    out = enclose(e, lo, hi)
    rng = np.random.default_rng(k)
    corners = np.array(list(itertools.product([x, x + wx], [y, y + wy])))
    pts = np.vstack([corners, rng.uniform(lo[0], hi[0], (60, 2))])
    for p in pts:
        assert inside(mp_value(e, p), out.lo[0], out.hi[0])


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_cell_residuals_contain_dense_samples_of_f_minus_the_linear_part(path):
    cfg = load_config(path)
    rng = np.random.default_rng(1)
    n = cfg.ndim
    width = (cfg.domain_upper - cfg.domain_lower) / np.array(cfg.cells)
    low = cfg.domain_lower + rng.integers(0, cfg.cells, (200, n)) * width
    r_lo, r_hi = residual_boxes(cfg.drift, cfg.A, low, low + width)
    x = low[:, None, :] + rng.uniform(0, 1, (200, 500, n)) * width
    fx, ax = cfg.drift(x), x @ cfg.A.T
    r = fx - ax
    slack = 4 * np.finfo(float).eps * (np.abs(fx) + np.abs(ax))  # this float evaluation's error
    assert np.all(r + slack >= r_lo[:, None, :]) and np.all(r - slack <= r_hi[:, None, :])
    # and tight: no wider than the sampled range by more than 20 % of a cell (16 % measured on
    # the Van der Pol cells, where x1^2 x2 varies most; a few ulps on the exactly linear rows)
    spread = (r_hi - r_lo) - (r.max(axis=1) - r.min(axis=1))
    assert np.all(spread <= 0.2 * width)


def test_true_means_of_the_nonlinear_system_lie_in_the_mean_set_of_their_action():
    cfg = load_config(ROOT / "configs" / "nonlinear" / "pendulum.yaml")
    from mtimdp_cli.abstraction import build_abstraction
    from mtimdp_cli.simulation import true_system
    from mtimdp_cli.target_boxes import box_input

    ab = build_abstraction(cfg)
    act, grid, g = ab.actions, ab.grid, ab.means
    truth = true_system(cfg, "nominal", 0)
    rng = np.random.default_rng(3)
    pick = rng.choice(act.n_choices, 300, replace=False)
    k = np.repeat(pick, 30)
    x = grid.centres(act.choice_state[k]) + rng.uniform(-0.5, 0.5, (len(k), 2)) * grid.width
    c = grid.centres(act.sub_refs[act.sub_ptr[k]])
    u, _ = box_input(ab.system, x, c, cfg.target_size / 2)
    m = truth.step(x, u) - c
    grp = g.of[act.sub_ptr[k]]
    assert np.all(m >= g.lo[grp] * grid.width) and np.all(m <= g.hi[grp] * grid.width)


@pytest.mark.slow
@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_closed_loop_of_the_true_nonlinear_system_violates_no_bound(path, tmp_path):
    from mtimdp_cli.pipeline import run_config

    out = run_config(path, tmp_path / "run")
    assert out["simulation"]["violations"] == 0
    assert out["solve"]["mean_lower"] > 0.3


def _raw(**system):
    raw = read_config_file(ROOT / "configs" / "nonlinear" / "pendulum.yaml")
    raw["system"] = {**raw["system"], **system}
    return raw


BAD = [
    ({"f": ["x1", "y2"]}, "system.f[1]: expected unknown name 'y2' (known: x1..x2, b, g, l, m, "
     "tau, e, pi), got 'y2'"),
    ({"f": ["x1"]}, "system.f: expected a list of 2 expressions (one per state), got ['x1']"),
    ({"f": ["x1", "os.system('ls')"]}, "system.f[1]: expected unknown function 'os.system'"),
    ({"constants": {"pi": 3}}, "system.constants.pi: expected a name that is not a state "
     "variable x1..xn, pi, e or a function, got pi"),
    ({"constants": {"g": "heavy"}}, "system.constants: expected a mapping of at most 100 "
     "{identifier: finite number}"),
    ({"f": ["x1", "log(x1)"]}, "system.f: expected a drift defined on every cell of the "
     "domain, got log of an interval that reaches 0 or below"),
    ({"lump": 2, "target_size": None}, "system.lump: expected 1 with system.f"),
    ({"f": ["x1 + tau * x2", "exp(exp(exp(100 * x2)))"]}, "system.f: expected successor means "
     "within 1e+06 cells of the reference point on every cell, got 1.8e+308 cells on cell"),
    ({"models": [{"A": [[1, 0], [0, 1]]}]}, "system.models: expected no vertex models with "
     "system.f"),
]


@pytest.mark.parametrize("system,message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_drifts_are_refused_naming_the_key(system, message):
    from mtimdp_cli.abstraction import build_abstraction

    raw = _raw(**system)
    raw["system"] = {k: v for k, v in raw["system"].items() if v is not None}
    with pytest.raises(ConfigError) as info:
        build_abstraction(parse_config(raw, source="p.yaml"))
    assert message in str(info.value)
