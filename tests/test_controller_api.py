"""The Controller API: one state ``(n,)`` or a batch ``(P, n)``, and the two agree.

Small controllers are built directly (no abstraction): a 2-D double integrator on a 4 x 4 grid,
single-cell target sets and a hand-written policy table, with an input box large enough that
every action is enabled in every cell (so the c* rule never needs a clip).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.controller import FORMAT_VERSION_TASK, Controller, ControlResult, Status

A_DI = np.array([[1.0, 1.0], [0.0, 1.0]])
N = 16  # 4 x 4 cells
TARGET_IDS = np.array([1, 4, 6, 9])
TARGET_MEMBERS = np.array([[0], [6], [9], [15]])
#: The automaton of "a, then b": q0 --a--> q1 --b--> q2 (accepting). Letters: bit 0 a, bit 1 b.
AUTOMATON = {
    "atoms": ["a", "b"], "states": ["q0", "q1", "q2"], "initial": 0,
    "accepting": [False, False, True],
    "delta": [[0, 1, 0, 1], [1, 1, 2, 2], [2, 2, 2, 2]],
    "regions": {"a": [[[-2.0, -2.0], [-1.0, 0.0]]], "b": [[[1.0, 1.0], [2.0, 2.0]]]},
}
Q = 3
#: (0.5, 0.5) is cell 10 of the [-2, 2]^2 grid, in no region (initial state 0).
X_MID, CELL_MID = np.array([0.5, 0.5]), 10


def _policy(rows: int, cols: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.choice(np.append(TARGET_IDS, -1), size=(rows, cols))


def _base(**kw) -> dict:
    out = dict(name="t", method="mtp", model="imdp", backend="bundled", horizon=3,
               domain_lower=[-2.0, -2.0], domain_upper=[2.0, 2.0], cells=(4, 4), A=A_DI,
               B=np.eye(2), q=[0.1, -0.2], u_lower=[-50.0, -50.0], u_upper=[50.0, 50.0],
               policy=_policy(3, N, 1), target_ids=TARGET_IDS, target_members=TARGET_MEMBERS,
               lower_bound=np.zeros(N), upper_bound=np.ones(N),
               goal=np.arange(N) == 15, unsafe=np.arange(N) == 0, alpha_union=0.01,
               alpha_paper=0.02, guarantee="covered")
    out.update(kw)
    return out


def plain() -> Controller:
    """Format 1, B = identity."""
    pol = _policy(3, N, 1)
    pol[0, CELL_MID], pol[1, CELL_MID] = 4, 9
    return Controller(**_base(policy=pol))


def skew() -> Controller:
    """Format 1, a general invertible B (rounding in ``G x`` is not trivially exact)."""
    return Controller(**_base(B=[[1.3, 0.2], [-0.1, 0.7]], A=[[0.9, 0.35], [-0.15, 1.05]],
                              q=[0.013, -0.27]))


def temporal(stationary: bool = False) -> Controller:
    """Format 2 with an automaton: policy (K, Q N), automaton state major."""
    rows = 1 if stationary else 3
    pol = _policy(rows, Q * N, 2)
    pol[:, 0 * N + CELL_MID] = 4  # q = 0 steers to target set 4 ...
    pol[:, 1 * N + CELL_MID] = 9  # ... q = 1 to target set 9
    pol[:, 2 * N:] = -1  # accepting layer: the task is done
    return Controller(**_base(
        horizon=0 if stationary else 3, policy=pol, goal=np.zeros(N, bool),
        unsafe=np.arange(N) == 3, format_version=FORMAT_VERSION_TASK, task="temporal",
        stationary=stationary, automaton=AUTOMATON, layer_bound=np.zeros((Q, N))))


def lumped() -> Controller:
    """Format 1, lump T = 2, per-step B (2, 1): B_T = [A B, B] is square."""
    return Controller(**_base(
        domain_lower=[-10.0, -10.0], domain_upper=[10.0, 10.0], B=[[0.5], [1.0]],
        q=[0.05, -0.1], u_lower=[-1000.0], u_upper=[1000.0], horizon=2,
        policy=_policy(2, N, 3), lump=2))


CONTROLLERS = {"plain": plain(), "skew": skew(), "temporal": temporal(),
               "stationary": temporal(stationary=True), "lumped": lumped()}

FIELDS = ("u", "action", "cell", "reference", "target_cell", "status")


def assert_row(one: ControlResult, many: ControlResult, i: int) -> None:
    """The single-state result equals row i of the batch result, field by field."""
    for name in FIELDS:
        a, b = getattr(one, name), getattr(many, name)
        assert np.shape(a) == np.shape(b)[1:], name
        np.testing.assert_array_equal(a, b[i], err_msg=name)  # NaN == NaN here


# -- property: one state agrees with the batch --------------------------------------------------

coord = st.one_of(st.floats(-12.0, 12.0), st.floats(-2.5, 2.5),
                  st.sampled_from([-10.0, -2.0, -1.0, 0.0, 1.0, 2.0, 10.0, np.nan, np.inf]))


@st.composite
def queries(draw, name: str):
    ctl = CONTROLLERS[name]
    P = draw(st.integers(1, 12))
    x = np.array(draw(st.lists(st.tuples(coord, coord), min_size=P, max_size=P)), np.float64)
    K = max(ctl.horizon, 1)
    if draw(st.booleans()):
        k = draw(st.integers(0, K + 1))
        ks = [k] * P
    else:
        ks = draw(st.lists(st.integers(0, K + 1), min_size=P, max_size=P))
        k = np.array(ks)
    qs = None
    if ctl.automaton is not None and draw(st.booleans()):
        qs = np.array(draw(st.lists(st.integers(0, Q - 1), min_size=P, max_size=P)))
    with_cell = draw(st.booleans())
    return ctl, x, k, ks, qs, with_cell


@pytest.mark.parametrize("name", list(CONTROLLERS))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_single_state_equals_batch_row(name, data):
    ctl, x, k, ks, qs, with_cell = data.draw(queries(name))
    cell = ctl.grid.locate(x) if with_cell else None
    many = ctl.input(x, k, q=qs, cell=cell)
    assert many.u.shape == (len(x), ctl.lump * ctl.B.shape[1])
    per_step = many.inputs(ctl.lump)
    for i in range(len(x)):
        one = ctl.input(x[i], ks[i], q=None if qs is None else int(qs[i]),
                        cell=None if cell is None else int(cell[i]))
        assert_row(one, many, i)
        assert isinstance(one.statuses, Status) and one.statuses == Status(int(many.status[i]))
        np.testing.assert_array_equal(one.inputs(ctl.lump), per_step[i])
    # the batch is also independent of its other members: each row alone gives the same row
    for i in range(len(x)):
        alone = ctl.input(x[i:i + 1], np.asarray(k)[i:i + 1] if np.ndim(k) else k,
                          q=None if qs is None else qs[i:i + 1],
                          cell=None if cell is None else cell[i:i + 1])
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(alone, f)[0], getattr(many, f)[i], err_msg=f)
    # automaton: initial_state and advance agree too
    q0 = ctl.initial_state(x)
    assert q0.shape == (len(x),)
    qa = ctl.advance(q0 if qs is None else qs, x)
    assert qa.shape == (len(x),)
    for i in range(len(x)):
        one0 = ctl.initial_state(x[i])
        assert np.ndim(one0) == 0 and one0 == q0[i]
        one_a = ctl.advance(int(q0[i] if qs is None else qs[i]), x[i])
        assert np.ndim(one_a) == 0 and one_a == qa[i]


# -- the regressions ----------------------------------------------------------------------------

def test_single_state_q_is_honoured():
    """Regression: the single-state branch passed the cell in the automaton slot and dropped q,
    so every q gave q = 0's action."""
    ctl = CONTROLLERS["temporal"]
    assert ctl.policy[0, CELL_MID] != ctl.policy[0, N + CELL_MID]
    r0 = ctl.input(X_MID, 0, q=0)
    r1 = ctl.input(X_MID, 0, q=1)
    assert r0.action == ctl.policy[0, 0 * N + CELL_MID] == 4
    assert r1.action == ctl.policy[0, 1 * N + CELL_MID] == 9
    assert r0.target_cell == 6 and r1.target_cell == 15
    assert ctl.input(X_MID, 0, q=2).statuses is Status.GOAL  # accepting: the task is done
    # the default q is the initial state after reading x's label (here 0)
    assert ctl.input(X_MID, 0).action == 4
    # a 0-d array q works as well
    assert ctl.input(X_MID, 0, q=np.int64(1)).action == 9


def test_single_state_cell_is_not_taken_for_q():
    """Regression: a given cell index went into q (cell 10 >= Q raised IndexError)."""
    ctl = CONTROLLERS["temporal"]
    ref = ctl.input(X_MID, 0)
    for cell in (CELL_MID, np.int64(CELL_MID), np.array(CELL_MID), np.array([CELL_MID])):
        got = ctl.input(X_MID, 0, cell=cell)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(got, f), getattr(ref, f), err_msg=f)
    both = ctl.input(X_MID, 0, q=1, cell=CELL_MID)
    assert both.action == 9 and both.cell == CELL_MID
    # plain controller too: cell is used as the cell
    p = CONTROLLERS["plain"]
    assert p.input(X_MID, 0, cell=CELL_MID).action == p.policy[0, CELL_MID] == 4
    assert p.input(X_MID, 1, cell=CELL_MID).action == p.policy[1, CELL_MID] == 9


@pytest.mark.parametrize("name", ["plain", "temporal", "stationary", "lumped"])
def test_initial_state_of_one_state(name):
    """Regression: ``initial_state`` of one (n,) state raised AxisError (or gave (n,))."""
    ctl = CONTROLLERS[name]
    one = ctl.initial_state(np.array([0.5, 0.5]))
    assert np.ndim(one) == 0 and one == 0
    batch = ctl.initial_state(np.array([[0.5, 0.5], [-1.5, -0.5], [1.5, 1.5]]))
    assert batch.shape == (3,) and batch.dtype == np.int64
    expected = [0, 1, 0] if ctl.automaton is not None else [0, 0, 0]
    assert batch.tolist() == expected
    if ctl.automaton is not None:
        a = ctl.initial_state(np.array([-1.5, -0.5]))  # in region a
        assert np.ndim(a) == 0 and a == 1
    assert ctl.initial_state(np.zeros((0, 2))).shape == (0,)


def test_advance_of_one_state():
    """Regression: ``advance(q, x)`` for one state (q int, x (n,)) raised AxisError."""
    ctl = CONTROLLERS["temporal"]
    assert ctl.advance(0, np.array([-1.5, -0.5])) == 1  # a
    assert ctl.advance(1, np.array([1.5, 1.5])) == 2  # b after a: accepting
    assert ctl.advance(0, np.array([1.5, 1.5])) == 0  # b before a
    assert ctl.advance(2, np.array([0.5, 0.5])) == 2
    assert np.ndim(ctl.advance(1, np.array([1.5, 1.5]))) == 0
    xs = np.array([[-1.5, -0.5], [1.5, 1.5], [1.5, 1.5], [0.5, 0.5]])
    assert ctl.advance(np.array([0, 1, 0, 2]), xs).tolist() == [1, 2, 0, 2]
    assert ctl.advance(1, xs).tolist() == [1, 2, 2, 1]  # one q for every point
    plain_ctl = CONTROLLERS["plain"]
    assert np.ndim(plain_ctl.advance(0, X_MID)) == 0 and plain_ctl.advance(0, X_MID) == 0
    assert plain_ctl.advance(0, xs).tolist() == [0, 0, 0, 0]


def test_lumped_inputs_of_one_state():
    """Regression: ``ControlResult.inputs(T)`` of a single-state result raised ValueError."""
    ctl = CONTROLLERS["lumped"]
    x = np.array([5.0, -3.0])
    one = ctl.input(x, 0)
    assert one.statuses is Status.OK and one.u.shape == (2,)
    u = one.inputs(2)
    assert u.shape == (2, 1)
    np.testing.assert_array_equal(u.ravel(), one.u)
    many = ctl.input(np.array([x, [-4.0, 7.0]]), 0)
    assert many.inputs(2).shape == (2, 2, 1)
    np.testing.assert_array_equal(many.inputs(2)[0], u)
    assert ctl.input(np.zeros((0, 2)), 0).inputs(2).shape == (0, 2, 1)
    # the per-step inputs, applied one after the other, reach the reference point c*
    step = ctl.system
    x1 = step.step(x, u[0])
    x2 = step.step(x1, u[1])
    np.testing.assert_allclose(x2, one.reference, atol=1e-9)
    assert np.array_equal(one.reference, ctl.grid.centres(np.array([one.target_cell]))[0])
    # a terminal status: NaN inputs of the same shape
    out = ctl.input(np.array([50.0, 0.0]), 0)
    assert out.statuses is Status.OUTSIDE and out.inputs(2).shape == (2, 1)
    assert np.all(np.isnan(out.inputs(2)))


def test_batch_q_is_honoured_per_point():
    """A (P,) q picks column ``q * N + cell`` per point; an int q applies to every point."""
    ctl = CONTROLLERS["temporal"]
    rng = np.random.default_rng(0)
    cells = np.flatnonzero(~ctl.unsafe)
    pick = rng.choice(cells, 200)
    x = ctl.grid.centres(pick) + rng.uniform(-0.45, 0.45, (200, 2)) * ctl.grid.width
    qs = rng.integers(0, 2, 200)  # non-accepting states
    k = rng.integers(0, 3, 200)
    res = ctl.input(x, k, q=qs)
    expected = ctl.policy[k, qs * N + pick]
    assert (expected >= 0).any() and (expected < 0).any()
    assert np.array_equal(res.action, expected)  # -1 = no action
    assert np.array_equal(res.status == Status.OK, expected >= 0)
    assert np.all(res.status[expected < 0] == Status.NO_ACTION)
    for q in (0, 1):
        r = ctl.input(x, 0, q=q)
        assert np.array_equal(r.action, ctl.policy[0, q * N + pick])
    assert ctl.input(x, 0, q=2).status_names == ["GOAL"] * 200  # accepting
    # stationary: one row, every step
    st_ctl = CONTROLLERS["stationary"]
    res = st_ctl.input(x, 7, q=qs)
    assert np.array_equal(res.action, st_ctl.policy[0, qs * N + pick])


def test_plain_input_steers_to_the_reference():
    """B invertible: ``A x + B u + q`` is the reference point c* returned, u in U."""
    for name in ("plain", "skew"):
        ctl = CONTROLLERS[name]
        rng = np.random.default_rng(4)
        x = rng.uniform(-2, 2, (500, 2))
        for k in range(ctl.horizon):
            res = ctl.input(x, k)
            ok = res.ok
            assert ok.sum() > 50
            nxt = x[ok] @ ctl.A.T + res.u[ok] @ ctl.B.T + ctl.q
            np.testing.assert_allclose(nxt, res.reference[ok], atol=1e-12)
            members = TARGET_MEMBERS[np.searchsorted(TARGET_IDS, res.action[ok]), 0]
            assert np.array_equal(res.target_cell[ok], members)
            assert np.array_equal(res.reference[ok], ctl.grid.centres(members))
            assert np.all((res.u[ok] >= ctl.u_lower) & (res.u[ok] <= ctl.u_upper))
        one = ctl.input(X_MID, 0)
        np.testing.assert_allclose(ctl.A @ X_MID + ctl.B @ one.u + ctl.q, one.reference,
                                   atol=1e-12)


def test_stationary_single_state():
    ctl = CONTROLLERS["stationary"]
    for k in (0, 1, 50):
        for q in (0, 1):
            one = ctl.input(X_MID, k, q=q)
            assert one.action == ctl.policy[0, q * N + CELL_MID] and one.statuses is Status.OK
            assert one.u.shape == (2,)
    assert ctl.input(X_MID, 3).action == 4  # default q: initial state 0
    in_a = np.array([-1.5, -0.5])  # region a: the default q is 1
    assert ctl.input(in_a, 0).action == ctl.policy[0, N + int(ctl.grid.locate(in_a[None])[0])]


def test_single_state_shapes_and_statuses():
    ctl = CONTROLLERS["plain"]
    one = ctl.input(X_MID, 0)
    assert one.u.shape == (2,) and one.reference.shape == (2,)
    for f in ("action", "cell", "target_cell", "status"):
        assert np.ndim(getattr(one, f)) == 0, f
    assert ctl.input(X_MID, ctl.horizon).statuses is Status.DONE
    assert ctl.input(np.array([1.5, 1.5]), 0).statuses is Status.GOAL
    assert ctl.input(np.array([-1.5, -1.5]), 0).statuses is Status.UNSAFE
    assert ctl.input(np.array([np.nan, 0.0]), 0).statuses is Status.OUTSIDE


def test_bad_queries_raise_value_error():
    ctl = CONTROLLERS["temporal"]
    x = np.array([[0.5, 0.5], [-1.5, -0.5]])
    for q in (-1, 3, np.array([0, 1, 0]), np.array([0.0, 1.0]), 1.5, np.array([[0, 1]])):
        with pytest.raises(ValueError, match="q must"):
            ctl.input(x, 0, q=q)
    for q in (-1, 3, 0.5, np.array([0, 1])):
        with pytest.raises(ValueError, match="q must"):
            ctl.input(X_MID, 0, q=q)
    with pytest.raises(ValueError, match="k must"):
        ctl.input(X_MID, np.array([0, 1]))
    with pytest.raises(ValueError, match="k must"):
        ctl.input(X_MID, -1)
    with pytest.raises(ValueError, match="cell must"):
        ctl.input(x, 0, cell=np.array([1, 2, 3]))
    with pytest.raises(ValueError, match="cell must"):
        ctl.input(x, 0, cell=np.array([1, 17]))
    with pytest.raises(ValueError, match="q must"):
        ctl.advance(-1, X_MID)
    with pytest.raises(ValueError, match="q must"):
        ctl.advance(np.array([0, 5]), x)
    with pytest.raises(ValueError, match="q must"):
        ctl.advance(np.array([0, 1, 2]), x)
    with pytest.raises(ValueError, match="x must"):
        ctl.advance(0, np.zeros(3))
    with pytest.raises(ValueError, match="x must"):
        ctl.initial_state(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="q must"):
        ctl.enabled_cells(0, q=3)
    with pytest.raises(ValueError, match="k must"):
        ctl.enabled_cells(-1)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_enabled_cells_agree_with_input(name):
    """``enabled_cells(k, q)``: the cells whose centre gets an action from ``input(., k, q)``
    (away from terminal cells and states), increasing."""
    ctl = CONTROLLERS[name]
    centres = ctl.grid.centres(np.arange(N))
    terminal = ctl.goal | ctl.unsafe
    layers = [None] + ([] if ctl.automaton is None else [0, 1])
    for k in range(max(ctl.horizon, 1) + 1):
        for q in layers:
            cells = ctl.enabled_cells(k, q)
            assert np.all(np.diff(cells) > 0) and cells.dtype == np.int64
            res = ctl.input(centres, k, q=q)
            has = res.action >= 0
            enabled = np.isin(np.arange(N), cells)
            assert np.array_equal(has, enabled & ~terminal & (res.status != Status.GOAL)), (k, q)
            for c in np.flatnonzero(has)[:3]:  # one state at a time: the same
                assert ctl.input(centres[c], k, q=q).action == res.action[c]
    if not ctl.stationary:
        assert len(ctl.enabled_cells(ctl.horizon)) == 0
