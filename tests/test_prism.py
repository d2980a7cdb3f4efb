"""PRISM explicit files (mtimdp_cli.solvers.prism): the export format, export -> read round trips,
strict validation of malformed files (exact FILE:LINE messages), the rmdp intermediate-state
encoding, the bound on the effect of raising zero lower bounds, and agreement with real PRISM
(skipped, with the reason, when PRISM is not installed)."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.errors import BackendError, InputError, ModelError
from mtimdp_cli.imdp import IMDP, from_entries
from mtimdp_cli.solvers import reference
from mtimdp_cli.solvers.bundled import solve
from mtimdp_cli.solvers.prism import (
    DEFAULT_EPS,
    explicit_model,
    export_build,
    export_prism,
    find_prism,
    pool_rows,
    read_prism,
    solve_prism,
)
from mtimdp_cli.solvers.solution import NO_ACTION

from .rows import hull_row
from .rows import pool_model as model

LINE = re.compile(r"^(\d+) (\d+) (\d+) \[([^\s\],]+),([^\s\],]+)\] (\S+)$")


# --------------------------------------------------------------------------------------------
# Models
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def di(di11) -> IMDP:
    return di11.imdp


@st.composite
def random_row(draw, n: int, zeros: bool) -> dict[int, tuple[float, float]]:
    """A feasible row; with ``zeros`` most lower bounds are 0 (the PAC rows look like that)."""
    succ = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=n)))
    w = np.array(draw(st.lists(st.integers(1, 5), min_size=len(succ), max_size=len(succ))), float)
    p = w / w.sum()
    shrink = np.array(draw(st.lists(st.sampled_from([0.0, 0.2, 0.6, 1.0, 1.0] if zeros
                                                    else [0.0, 0.0, 0.3, 1.0]),
                                    min_size=len(succ), max_size=len(succ))))
    grow = np.array(draw(st.lists(st.sampled_from([0.0, 0.05, 0.4, 1.0]), min_size=len(succ),
                                  max_size=len(succ))))
    lo = p * (1 - shrink)
    hi = np.minimum(1.0, p + grow)
    return {j: (float(a), float(b)) for j, a, b in zip(succ, lo, hi, strict=True)}


@st.composite
def random_imdp(draw, subregions: bool = False, zeros: bool = False) -> IMDP:
    """Random feasible model: pooled rows, states without choices, goal/avoid states with and
    without choices, optional sub-region rows (the choice's row is their hull)."""
    n = draw(st.integers(2, 8))
    rows, choices = [], []
    for s in range(n):
        k = draw(st.sampled_from([1, 2, 3, 0]))
        for a in sorted(draw(st.sets(st.integers(0, 9), min_size=k, max_size=k))):
            if choices and draw(st.integers(0, 3)) == 0:
                _, _, r, subs = choices[draw(st.integers(0, len(choices) - 1))]
                choices.append((s, a, r, subs))
            elif subregions:
                subs = []
                for _ in range(draw(st.integers(1, 3))):
                    rows.append(draw(random_row(n, zeros)))
                    subs.append(len(rows) - 1)
                rows.append(hull_row([rows[r] for r in subs]))
                choices.append((s, a, len(rows) - 1, subs))
            else:
                rows.append(draw(random_row(n, zeros)))
                choices.append((s, a, len(rows) - 1, None))
    goal = [s for s in range(n) if draw(st.integers(0, 3)) == 0]
    avoid = [s for s in range(n) if draw(st.integers(0, 4)) == 0]
    if not rows:
        rows.append({0: (1.0, 1.0)})
    return model(n, rows, choices, goal, avoid)


def expected_entries(m: IMDP, eps: float):
    """What the .tra must list for each original choice: the documented raise, written out
    independently of the exporter: ``lo = 0 -> min(eps, hi, (1 - sum lo) / n0)``, entries that
    stay at 0 left out. Returns (state, action, col, lo, hi) arrays sorted by state, action."""
    choice, col, lo, hi = m.choice_entries()
    slack = 1 - np.bincount(choice, lo, minlength=m.n_choices)
    n0 = np.bincount(choice, lo == 0, minlength=m.n_choices)
    raised = np.minimum(np.minimum(eps, hi), np.maximum(slack, 0)[choice] /
                        np.maximum(n0, 1)[choice])
    new_lo = np.where(lo == 0, raised, lo)
    keep = new_lo > 0
    state = m.choice_state[choice]
    return (state[keep], m.choice_action[choice][keep], col[keep], new_lo[keep], hi[keep])


def entries_of(m: IMDP):
    choice, col, lo, hi = m.choice_entries()
    return m.choice_state[choice], m.choice_action[choice], col, lo, hi


def assert_same_entries(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


# --------------------------------------------------------------------------------------------
# Export format
# --------------------------------------------------------------------------------------------

def test_tra_format_on_the_built_double_integrator(di, tmp_path):
    exp = export_prism(di, tmp_path, "di", 5, model="imdp")
    lines = exp.tra.read_text().splitlines()
    S, C, T = (int(x) for x in lines[0].split())
    n_absorbing = int(np.sum(np.diff(di.state_ptr) == 0))
    assert (S, C, T) == (exp.states, exp.choices, exp.transitions)
    assert (S, C, T) == (122, 241 + n_absorbing, di.n_transitions + n_absorbing)
    body = [LINE.match(ln) for ln in lines[1:]]
    assert all(body), [ln for ln, b in zip(lines[1:], body, strict=True) if not b][:3]
    assert len(body) == T and " [" not in exp.tra.read_text().replace(" [", "", T)
    keys = np.array([[int(b.group(1)), int(b.group(2)), int(b.group(3))] for b in body])
    order = np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))
    assert np.array_equal(order, np.arange(T)), "lines sorted by src, choice, dst"
    assert len({(k[0], k[1]) for k in keys}) == C
    assert set(keys[:, 0]) == set(range(S)), "every state has a choice"
    lo = np.array([float(b.group(4)) for b in body])
    hi = np.array([float(b.group(5)) for b in body])
    assert lo.min() > 0 and np.all(lo <= hi) and hi.max() <= 1
    # Zero lower bounds appear as eps; nothing else is touched.
    assert np.sum(lo == DEFAULT_EPS) == np.sum(di.choice_entries()[2] == 0)
    labels = {b.group(6) for b in body}
    assert "absorb" in labels and all(lab == "absorb" or re.fullmatch(r"a\d+", lab)
                                      for lab in labels)
    # Absorbing states (no choice in the model) carry exactly one [1,1] self-loop.
    for s in np.flatnonzero(np.diff(di.state_ptr) == 0):
        assert f"{s} 0 {s} [1.0,1.0] absorb" in lines
    lab = exp.lab.read_text().splitlines()
    assert lab[0] == '0="init" 1="goal" 2="unsafe"' and len(lab) == S + 1
    assert lab[1 + 121] == "121: 2", "the sink (last state) is unsafe, not initial"
    assert exp.sta.read_text().splitlines()[:2] == ["(s)", "0:(0)"]
    assert exp.pctl.read_text() == 'Pmaxmin=? [ !"unsafe" U<=5 "goal" ]\n'
    script = exp.script.read_text()
    assert os.access(exp.script, os.X_OK)
    assert ("-importmodel di.tra,sta,lab -ex -pf 'Pmaxmin=? [ !\"unsafe\" U<=5 \"goal\" ]' "
            "-exportvector di.lower.txt -exportstrat di.strategy.txt:states=false") in script
    assert '"${PRISM:-prism}"' in script


def test_export_is_deterministic_and_rmdp_adds_intermediate_states(di, tmp_path):
    a = export_prism(di, tmp_path / "a", "m", 5, model="rmdp")
    b = export_prism(di, tmp_path / "b", "m", 5, model="rmdp")
    for x, y in zip(a.paths, b.paths, strict=True):
        assert x.read_bytes() == y.read_bytes()
    assert a.model == "rmdp" and a.steps == 2 and a.original_states == 122
    assert a.property == 'Pmaxmin=? [ !"unsafe" U<=10 "goal" ]'
    distinct_sub_rows = len(np.unique(di.sub_rows))
    assert a.states == 122 + distinct_sub_rows
    lab = a.lab.read_text().splitlines()
    assert len(lab) == 1 + 122, "intermediate states carry no label"


def reference_tra(m: IMDP) -> str:
    """The .tra of an encoded model, one transition at a time (the exporter's independent
    twin: no pooling of entry texts, no chunks)."""
    lines = [f"{m.n_states} {m.n_choices} {m.n_transitions}\n"]
    for c in range(m.n_choices):
        s = int(m.choice_state[c])
        k = c - int(m.state_ptr[s])
        a = int(m.choice_action[c])
        label = {-1: "absorb", -2: "sub"}.get(a, f"a{a}")
        r = int(m.choice_row[c])
        for j in range(int(m.row_ptr[r]), int(m.row_ptr[r + 1])):
            lines.append(f"{s} {k} {int(m.cols[j])} [{float(m.lo[j])!r},{float(m.hi[j])!r}] "
                         f"{label}\n")
    return "".join(lines)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(m=random_imdp(subregions=True, zeros=True), model_kind=st.sampled_from(["imdp", "rmdp"]),
       chunk=st.sampled_from([1, 2, 5, 1 << 14]))
def test_tra_text_equals_a_line_by_line_writer(m, model_kind, chunk, tmp_path):
    from mtimdp_cli.solvers.explicit import choice_labels, choice_local, choice_text, entry_texts

    enc = explicit_model(m, model_kind, DEFAULT_EPS).model
    exp = export_prism(m, tmp_path, "m", 3, model=model_kind)
    assert exp.tra.read_text() == reference_tra(enc)
    # Any piece size gives the same text.
    labels = choice_labels(enc.choice_action)
    pre = [f"{s} {k} " for s, k in zip(enc.choice_state.tolist(), choice_local(enc).tolist(),
                                       strict=True)]
    post = [f" {label}\n" for label in labels]
    pieces = list(choice_text(enc, entry_texts(enc, "{c} [{lo},{hi}]"), pre, post,
                              chunk_entries=chunk))
    assert "".join(pieces) == reference_tra(enc).split("\n", 1)[1]
    if chunk == 1:  # a piece ends after the choice that reaches the size
        assert len(pieces) == enc.n_choices


def test_export_rejects_bad_arguments(di, tmp_path):
    with pytest.raises(ModelError, match="eps must be > 0"):
        export_prism(di, tmp_path, "m", 5, eps=0.0)
    with pytest.raises(ModelError, match="export name"):
        export_prism(di, tmp_path, "a,b", 5)
    with pytest.raises(ModelError, match="horizon"):
        export_prism(di, tmp_path, "m", -1)
    with pytest.raises(ModelError, match="unknown model"):
        export_prism(di, tmp_path, "m", 5, model="hull")
    assert not list(tmp_path.iterdir()), "nothing written"


def test_export_build_names_the_folder_after_config_and_method(di, tmp_path):
    exp = export_build(di, "double integrator", "mtp", 5, root=tmp_path)
    assert exp.folder == tmp_path / "double_integrator-mtp"
    assert exp.tra.name == "double_integrator-mtp.tra" and exp.model == "rmdp"


# --------------------------------------------------------------------------------------------
# Round trips
# --------------------------------------------------------------------------------------------

def test_round_trip_on_the_built_double_integrator(di, tmp_path):
    exp = export_prism(di, tmp_path, "di", 5)
    pm = read_prism(exp.tra)
    got = pm.imdp
    assert got.n_states == di.n_states
    np.testing.assert_array_equal(got.state_ptr, di.state_ptr)
    np.testing.assert_array_equal(got.choice_action, di.choice_action)
    np.testing.assert_array_equal(got.goal, di.goal)
    np.testing.assert_array_equal(got.avoid, di.avoid)
    assert_same_entries(entries_of(got), expected_entries(di, DEFAULT_EPS))
    assert pm.absorbing == int(np.sum(np.diff(di.state_ptr) == 0))
    assert pm.action_names[int(di.choice_action[0])] == f"a{di.choice_action[0]}"
    assert got.n_rows < got.n_choices, "identical rows are pooled again"
    # Exporting what was read gives the same bytes.
    again = export_prism(got, tmp_path / "again", "di", 5)
    assert again.tra.read_bytes() == exp.tra.read_bytes()
    assert again.lab.read_bytes() == exp.lab.read_bytes()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(m=random_imdp(subregions=False, zeros=True), eps=st.sampled_from([1e-12, 1e-3]))
def test_round_trip_on_random_models(m, eps, tmp_path):
    exp = export_prism(m, tmp_path, "m", 3, eps=eps)
    got = read_prism(exp.tra).imdp
    np.testing.assert_array_equal(got.goal, m.goal)
    np.testing.assert_array_equal(got.avoid, m.avoid)
    sure_loop = _sole_sure_self_loops(m)
    keep = ~np.isin(m.choice_state, sure_loop)
    np.testing.assert_array_equal(got.choice_action, m.choice_action[keep])
    exp_entries = expected_entries(m, eps)
    drop = np.isin(exp_entries[0], sure_loop)
    assert_same_entries(entries_of(got), tuple(x[~drop] for x in exp_entries))


def _sole_sure_self_loops(m: IMDP) -> np.ndarray:
    """States whose only choice is a sure self-loop: read back as states without a choice."""
    out = []
    for s in range(m.n_states):
        if m.state_ptr[s + 1] - m.state_ptr[s] == 1:
            r = m.choice_row[m.state_ptr[s]]
            a, b = m.row_ptr[r], m.row_ptr[r + 1]
            if b - a == 1 and m.cols[a] == s and m.lo[a] == 1 and m.hi[a] == 1:
                out.append(s)
    return np.array(out, np.int64)


def test_pool_rows_shares_identical_rows_only():
    row_ptr = np.array([0, 2, 4, 6, 7])
    cols = np.array([0, 1, 0, 1, 0, 2, 1])
    lo = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0])
    hi = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0])
    choice_row, ptr, c, a, b = pool_rows(row_ptr, cols, lo, hi)
    assert choice_row.tolist() == [0, 0, 1, 2]
    assert ptr.tolist() == [0, 2, 4, 5] and c.tolist() == [0, 1, 0, 2, 1]


# --------------------------------------------------------------------------------------------
# Reading files other tools wrote
# --------------------------------------------------------------------------------------------

def write_model(folder: Path, tra: str, lab: str = '0="init" 1="goal" 2="unsafe"\n',
                name: str = "m") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.tra").write_text(tra)
    (folder / f"{name}.lab").write_text(lab)
    return folder / f"{name}.tra"


DYNABS_TRA = """5 5 9
0 0 0 1.0
1 0 1 1
2 0 0 [0.1,0.3] a_7
2 0 1 [0.6,0.8] a_7
2 0 3 [0.05,0.2] a_7
2 1 1 [0.2,0.5] a_2
2 1 4 [0.5,0.8] a_2
3 0 1 [0.5,0.9] a_7
3 0 0 [0.1,0.5] a_7
"""
DYNABS_LAB = """0="init" 1="deadlock" 2="reached" 3="failed"
0: 3
1: 2
2: 0
3: 0
"""


def test_dynabs_style_file(tmp_path):
    # State 0 = "failed" and 1 = "reached": unlabelled sure self-loops (absorbing); plain
    # probabilities; action labels of another tool; successors of state 3 not sorted; state 4
    # has no choice at all (a deadlock, value 0).
    tra = write_model(tmp_path, DYNABS_TRA, DYNABS_LAB)
    pm = read_prism(tra, goal_label="reached", avoid_label="failed")
    m = pm.imdp
    assert pm.absorbing == 2
    assert m.goal.tolist() == [False, True, False, False, False]
    assert m.avoid.tolist() == [True, False, False, False, False]
    assert np.diff(m.state_ptr).tolist() == [0, 0, 2, 1, 0]
    # Ids in order of first appearance: a_7 -> 0, a_2 -> 1; a state's choices sorted by id.
    assert pm.action_names == {0: "a_7", 1: "a_2"}
    assert m.choice_action.tolist() == [0, 1, 0]
    assert set(pm.labels) == {"init", "deadlock", "reached", "failed"}
    sol = solve(m, 2)
    # State 3 at K=1: goal gets its lower bound 0.5, the remaining mass goes to the failed state.
    assert sol.lower[3] == pytest.approx(0.5)
    # State 2, choice a_7: lower bounds give 0.1 * 0 + 0.6 * 1 + 0.05 * 0.5 (state 3 is worth 0.5
    # with one step left) = 0.625; the remaining 0.25 goes to the lowest values first: failed
    # takes 0.2 (its gap), state 3 the other 0.05 -> 0.625 + 0.05 * 0.5 = 0.65. Choice a_2:
    # 0.2 (state 4, a deadlock, takes all it can). Best: a_7.
    assert sol.lower[2] == pytest.approx(0.65)
    assert sol.policy[0, 2] == 0


def test_labels_a_number_keep_their_number_and_unlabelled_choices(tmp_path):
    tra = write_model(tmp_path, "2 3 3\n0 0 1 [1,1] a5\n0 1 1 [1,1] a3\n0 2 1 [1,1]\n"
                      "1 0 1 [1,1] a5\n".replace("2 3 3", "2 4 4"))
    pm = read_prism(tra)
    # Not every label is a<number> (one choice has none): ids by first appearance.
    assert pm.action_names == {0: "a5", 1: "a3", 2: "#2"}
    tra = write_model(tmp_path, "2 3 3\n0 0 1 [1,1] a5\n0 1 1 [1,1] a3\n1 0 1 [1,1] a5\n")
    pm = read_prism(tra)
    assert pm.action_names == {3: "a3", 5: "a5"} and pm.imdp.choice_action.tolist() == [3, 5]


def test_repeated_label_within_a_state_is_disambiguated(tmp_path):
    tra = write_model(tmp_path, "2 2 2\n0 0 1 [1,1] go\n0 1 1 [1,1] go\n")
    pm = read_prism(tra)
    assert pm.action_names == {0: "go", 1: "go#1"}


# --------------------------------------------------------------------------------------------
# Malformed files: the exact FILE:LINE message
# --------------------------------------------------------------------------------------------

GOOD = "3 3 4\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n0 1 2 [1,1] b\n1 0 1 [1,1] c\n"
BAD_TRA = [
    ("three states\n0 0 1 [1,1] a\n", 1,
     "bad header: expected 'states choices transitions' (3 integers), got 'three states'"),
    ("3 3 5\n" + GOOD.split("\n", 1)[1], 1,
     "header says 5 transitions, the file has 4 transition lines"),
    ("3 4 4\n" + GOOD.split("\n", 1)[1], 1, "header says 4 choices, the file has 3"),
    ("3 3 4\n1 0 1 [1,1] c\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n0 1 2 [1,1] b\n", 3,
     "lines are not sorted by source state then choice: '0 0 ...' after '1 0 ...'"),
    ("3 2 3\n0 1 2 [1,1] b\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n", 2,
     "choice index gap: state 0 has choice 1, expected 0"),
    ("3 2 3\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n0 2 2 [1,1] b\n", 4,
     "choice index gap: state 0 has choice 2, expected 1"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 3 [0.4,0.7] a\n", 3,
     "successor state 3 out of range 0..2 (header: 3 states)"),
    ("3 1 2\n3 0 1 [0.3,0.6] a\n3 0 2 [0.4,0.7] a\n", 2,
     "source state 3 out of range 0..2 (header: 3 states)"),
    ("3 1 2\n0 0 1 [0.3, 0.6] a\n0 0 2 [0.4,0.7] a\n", 2,
     "spaces inside brackets in '0 0 1 [0.3, 0.6] a': write intervals as [lo,hi] without "
     "spaces"),
    ("3 1 2\n0 0 1 [0.3,0.6]\n0 0 2 [ 0.4,0.7]\n", 3,
     "spaces inside brackets in '0 0 2 [ 0.4,0.7]': write intervals as [lo,hi] without "
     "spaces"),
    ("3 1 2\n0 0 1 [-0.1,0.6] a\n0 0 2 [0.4,1] a\n", 2,
     "bounds [-0.1,0.6] are not an interval inside [0, 1] (negative bound)"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,1.5] a\n", 3,
     "bounds [0.4,1.5] are not an interval inside [0, 1] (bound > 1)"),
    ("3 1 2\n0 0 1 [0.7,0.6] a\n0 0 2 [0.4,1] a\n", 2,
     "bounds [0.7,0.6] are not an interval inside [0, 1] (lower bound > upper bound)"),
    ("3 2 3\n0 0 1 [1,1] a\n1 0 1 [0.6,0.7] a\n1 0 2 [0.5,0.7] a\n", 3,
     "choice 0 of state 1 is infeasible: sum of lower bounds 1.1, sum of upper bounds 1.4 "
     "(need sum lo <= 1 <= sum hi)"),
    ("3 2 3\n0 0 1 [1,1] a\n1 0 1 [0.3,0.4] a\n1 0 2 0.5 a\n", 3,
     "choice 0 of state 1 is infeasible: sum of lower bounds 0.8, sum of upper bounds 0.9 "
     "(need sum lo <= 1 <= sum hi)"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 1 [0.4,0.7] a\n", 3,
     "successor 1 listed twice in choice 0 of state 0"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] b\n", 3,
     "action label 'b' differs from the choice's first line ('a')"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4;0.7] a\n", 3,
     "bad probability in '0 0 2 [0.4;0.7] a': expected [lo,hi] (no spaces) or a number"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7,0.8] a\n", 3,
     "bad probability in '0 0 2 [0.4,0.7,0.8] a': expected [lo,hi] (no spaces) or a number"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 x 2 [0.4,0.7] a\n", 3,
     "expected non-negative integers for source, choice and successor state: "
     "'0 x 2 [0.4,0.7] a'"),
    ("3 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a extra\n", 3,
     "expected 'src choice dst [lo,hi] action' (4 or 5 fields), got 6 fields: "
     "'0 0 2 [0.4,0.7] a extra'"),
    ("", 1, "empty file: expected the header 'states choices transitions'"),
]


@pytest.mark.parametrize("text, line, message", BAD_TRA)
def test_malformed_tra_names_file_and_line(tmp_path, text, line, message):
    tra = write_model(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_prism(tra)
    assert str(err.value) == f"{tra}:{line}: {message}"


def test_error_lines_count_blank_lines_and_later_chunks(tmp_path, monkeypatch):
    import mtimdp_cli.solvers.prism_read as prism

    monkeypatch.setattr(prism, "_LINES_PER_CHUNK", 3)  # the error sits in a later chunk
    body = "".join(f"{s} 0 {s} [1,1] a\n" for s in range(6))
    tra = write_model(tmp_path, "\n8 7 7\n" + body + "\n6 0 7 [0.5,1.5] a\n")
    with pytest.raises(InputError) as err:
        read_prism(tra)
    assert str(err.value) == (f"{tra}:10: bounds [0.5,1.5] are not an interval inside [0, 1] "
                              "(bound > 1)")


BAD_LAB = [
    ('0="init" 1=goal\n', 1, "bad label declarations '0=\"init\" 1=goal': expected 0=\"init\" "
     '1="goal" ...'),
    ('0="init" 1="goal"\n0: 0\n7: 1\n', 3, "state 7 out of range: the .tra file has 3 states"),
    ('0="init" 1="goal"\n0: 0\n1: 4\n', 3, "label index 4 is not declared on line 1"),
    ('0="init" 1="goal"\n0 0\n', 2, "expected 'state: label-index ...', got '0 0'"),
]


@pytest.mark.parametrize("text, line, message", BAD_LAB)
def test_malformed_lab_names_file_and_line(tmp_path, text, line, message):
    tra = write_model(tmp_path, GOOD, text)
    with pytest.raises(InputError) as err:
        read_prism(tra, avoid_label=None)
    assert str(err.value) == f"{tra.with_suffix('.lab')}:{line}: {message}"


def test_unknown_label_lists_the_labels_of_the_file(tmp_path):
    tra = write_model(tmp_path, DYNABS_TRA, DYNABS_LAB)
    with pytest.raises(InputError) as err:
        read_prism(tra)  # goal / unsafe: this file calls them reached / failed
    assert str(err.value) == (f"{tra.with_suffix('.lab')}:1: no label 'goal' (the goal label); "
                              "labels in this file: init, deadlock, reached, failed")
    with pytest.raises(InputError, match="no label 'unsafe' \\(the avoid label\\)"):
        read_prism(tra, goal_label="reached")
    assert read_prism(tra, goal_label="reached", avoid_label=None).imdp.avoid.sum() == 0


def test_missing_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_prism(tmp_path / "none.tra")
    (tmp_path / "m.tra").write_text(GOOD)
    with pytest.raises(InputError) as err:
        read_prism(tmp_path / "m.tra")
    assert str(err.value) == (f"{tmp_path / 'm.tra'}: the labels file m.lab is missing (it must "
                              "lie beside the .tra file)")


# --------------------------------------------------------------------------------------------
# The rmdp encoding and the eps bound (bundled solver on the encoded / re-read models)
# --------------------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_imdp(subregions=True), horizon=st.integers(0, 5))
def test_rmdp_encoding_equals_the_rmdp_solver(m, horizon):
    ex = explicit_model(m, "rmdp", eps=0.0)
    S = m.n_states
    exact = solve(m, horizon, model="rmdp")
    enc = solve(ex.model, ex.steps * horizon)
    np.testing.assert_allclose(enc.lower[:S], exact.lower, atol=1e-12, rtol=0)
    np.testing.assert_allclose(enc.upper[:S], exact.upper, atol=1e-12, rtol=0)
    # The encoded policy at even steps is an action of the original model with the same value.
    policy = enc.policy[::ex.steps, :S] if horizon else np.zeros((0, S), np.int64)
    active = ~(m.goal | m.avoid) & (np.diff(m.state_ptr) > 0)
    assert np.all((policy >= 0) == active[None, :])
    np.testing.assert_allclose(reference.evaluate_policy(m, horizon, policy, "rmdp"),
                               exact.lower, atol=1e-12, rtol=0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(m=random_imdp(subregions=True, zeros=True), horizon=st.integers(1, 6),
       kind=st.sampled_from(["imdp", "rmdp"]), eps=st.sampled_from([1e-3, 1e-6]))
def test_raising_zero_lower_bounds_moves_values_by_at_most_the_bound(m, horizon, kind, eps,
                                                                      tmp_path):
    exp = export_prism(m, tmp_path, "m", horizon, model=kind, eps=eps)
    raised = read_prism(exp.tra).imdp
    S = m.n_states
    exact = solve(m, horizon, model=kind)
    got = solve(raised, exp.steps * horizon)
    # The documented bound: K * (largest total raise of one row, per level) <= K * n0max * eps.
    n0 = np.bincount(np.repeat(np.arange(m.n_rows), m.row_lengths), m.lo == 0,
                     minlength=m.n_rows)
    levels = 2 if exp.steps == 2 else 1
    L_max = int(np.diff(m.sub_ptr).max(initial=1)) if m.sub_ptr is not None else 1
    # (up to rounding: the two sides multiply the same factors in another order)
    assert exp.value_bound <= horizon * eps * (n0.max(initial=0) + (L_max if levels == 2 else 0)) \
        * (1 + 1e-12)
    bound = exp.value_bound + 1e-12
    # Raising lower bounds shrinks every interval set: pessimistic values can only rise and
    # optimistic ones only fall, by at most the bound.
    assert np.all(got.lower[:S] >= exact.lower - 1e-12)
    assert np.all(got.lower[:S] <= exact.lower + bound)
    assert np.all(got.upper[:S] <= exact.upper + 1e-12)
    assert np.all(got.upper[:S] >= exact.upper - bound)


def test_the_eps_bound_is_not_vacuous():
    # One choice: goal [0, 1], sink [0, 1] (n0 = 2). Exact pessimistic value 0; with eps the
    # goal keeps eps: value eps per step... over K steps the bound K * 2 eps holds and the value
    # moves by eps > 0.
    m = model(3, [{1: (0.0, 1.0), 2: (0.0, 1.0)}], [(0, 0, 0, None)], goal=(1,), avoid=(2,))
    ex = explicit_model(m, "imdp", eps=1e-3)
    got = solve(ex.model, 3)
    assert got.lower[0] == pytest.approx(1e-3) and ex.value_bound(3) == pytest.approx(6e-3)
    assert got.upper[0] == pytest.approx(1 - 1e-3)


def test_a_row_without_slack_drops_its_zero_entries_exactly():
    # goal [1, 1] and sink [0, 0.5]: sum lo = 1, so the sink can only get 0. Raising its lower
    # bound would make the row infeasible; the entry is left out instead (exact).
    m = model(3, [{1: (1.0, 1.0), 2: (0.0, 0.5)}], [(0, 0, 0, None)], goal=(1,))
    ex = explicit_model(m, "imdp", eps=1e-6)
    r = ex.model.choice_row[0]
    assert ex.model.cols[ex.model.row_ptr[r]:ex.model.row_ptr[r + 1]].tolist() == [1]
    assert ex.raise_bound == 0.0


# --------------------------------------------------------------------------------------------
# Finding and running PRISM
# --------------------------------------------------------------------------------------------

def test_missing_prism_names_the_options(monkeypatch):
    monkeypatch.setenv("MTIMDP_PRISM", "/nonexistent")
    with pytest.raises(BackendError) as err:
        find_prism()
    assert str(err.value) == (
        "PRISM not found: '/nonexistent' (from MTIMDP_PRISM) is not an executable file; "
        "install PRISM (>= 4.8, https://www.prismmodelchecker.org) and pass the PRISM "
        "executable (`prism`), set "
        "MTIMDP_PRISM, or put `prism` on PATH")
    monkeypatch.delenv("MTIMDP_PRISM")
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(BackendError, match="no `prism` on PATH"):
        find_prism()


def fake_prism(tmp_path: Path, output: str, status: int) -> Path:
    exe = tmp_path / "fake-prism"
    exe.write_text(f"#!/bin/sh\ncat <<'EOF'\n{output}\nEOF\nexit {status}\n")
    exe.chmod(0o755)
    return exe


def test_prism_errors_are_detected_even_with_exit_status_0(tmp_path):
    m = model(3, [{1: (0.3, 0.6), 2: (0.4, 0.7)}], [(0, 0, 0, None)], goal=(1,), avoid=(2,))
    exe = fake_prism(tmp_path, "PRISM\n=====\n\nError: Transition probability has lower bound "
                     "of 0 in state (0).", 0)
    with pytest.raises(BackendError) as err:
        solve_prism(m, 1, prism=exe)
    assert str(err.value) == ("PRISM failed: Error: Transition probability has lower bound of 0 "
                              "in state (0).")
    exe = fake_prism(tmp_path, "no output files", 0)
    with pytest.raises(BackendError, match="PRISM wrote no lower.txt, strategy.txt"):
        solve_prism(m, 1, prism=exe)
    exe = fake_prism(tmp_path, "java.lang.OutOfMemoryError", 1)
    with pytest.raises(BackendError, match="exited with status 1: java.lang.OutOfMemoryError"):
        solve_prism(m, 1, prism=exe)


def real_prism() -> str:
    """PRISM from $MTIMDP_PRISM or PATH; skip (visibly) when there is none."""
    exe = os.environ.get("MTIMDP_PRISM") or shutil.which("prism")
    if not exe or not shutil.which(exe):
        pytest.skip("PRISM not found: set MTIMDP_PRISM or put prism on PATH")
    return exe


@pytest.mark.prism
@pytest.mark.parametrize("kind", ["imdp", "rmdp"])
def test_prism_agrees_with_the_bundled_solver_on_the_double_integrator(di, kind, tmp_path):
    exe = real_prism()
    sol = solve_prism(di, 5, model=kind, prism=exe, workdir=tmp_path)
    ref = solve(di, 5, model=kind)
    bound = explicit_model(di, kind, DEFAULT_EPS).value_bound(5)
    # PRISM's values, moved outwards by the eps bound, bracket the exact ones.
    assert np.all(sol.lower <= ref.lower + 1e-12) and np.all(sol.upper >= ref.upper - 1e-12)
    np.testing.assert_allclose(sol.lower, ref.lower, atol=2 * bound + 1e-12, rtol=0)
    np.testing.assert_allclose(sol.upper, ref.upper, atol=2 * bound + 1e-12, rtol=0)
    assert np.abs(sol.lower - ref.lower).max() < 1e-6  # PRISM's own precision, with room
    # PRISM's strategy, replayed on the exact model, achieves the bundled robust value.
    assert sol.policy.shape == (5, di.n_states)
    achieved = reference.evaluate_policy(di, 5, sol.policy, kind)
    np.testing.assert_allclose(achieved, ref.lower, atol=2 * bound + 1e-12, rtol=0)
    inactive = di.goal | di.avoid | (np.diff(di.state_ptr) == 0)
    assert np.all(sol.policy[:, inactive] == NO_ACTION)
    assert (tmp_path / "prism.log").is_file()


@pytest.mark.prism
def test_prism_on_hand_made_models(tmp_path):
    exe = real_prism()
    # Self-loop 0 [0.4, 0.6], goal 1 [0.3, 0.5], sink 2 [0.1, 0.2]; K = 3: lower 0.525, upper
    # 0.78 (worked out in tests/test_solver_bundled.py).
    m = from_entries(3, np.array([0]), np.array([4]), np.zeros(3, np.int64), np.arange(3),
                     np.array([0.4, 0.3, 0.1]), np.array([0.6, 0.5, 0.2]),
                     np.array([False, True, False]), np.array([False, False, True]))
    sol = solve_prism(m, 3, prism=exe)
    assert sol.lower.tolist() == pytest.approx([0.525, 1.0, 0.0], abs=1e-12)
    assert sol.upper.tolist() == pytest.approx([0.78, 1.0, 0.0], abs=1e-12)
    assert sol.policy.tolist() == [[4, -1, -1]] * 3
    # The rmdp example: two sub-regions A (0.7) and B (0.75) of one choice, hull 0.4.
    rows = [{1: (0.3, 0.8), 2: (0.0, 0.3), 3: (0.0, 0.3)}, {1: (0.3, 0.8), 2: (0.2, 0.3)},
            {1: (0.75, 0.8), 3: (0.2, 0.3)}]
    m = model(4, rows, [(0, 4, 0, [1, 2])], goal=(1,))
    exact = solve_prism(m, 1, model="rmdp", prism=exe)
    hull_sol = solve_prism(m, 1, model="imdp", prism=exe)
    assert exact.lower[0] == pytest.approx(0.7, abs=1e-9)
    assert hull_sol.lower[0] == pytest.approx(0.4, abs=1e-9)
    assert exact.upper[0] == pytest.approx(0.8, abs=1e-9)


# --------------------------------------------------------------------------------------------
# PRISM 4.10's comment lines; a hand-worked 6-state robot
# --------------------------------------------------------------------------------------------

DATA = Path(__file__).resolve().parent / "data"


def test_prism_410_comment_lines_and_hand_worked_values():
    """tests/data/robot6.tra starts with '# Transitions (IMDP)', robot6.lab with '# Labels'.

    Worked by hand (goal 5, unsafe 4; 2, 4, 5 are absorbing self-loops). One step left:
    state 1 (east: 4 in [0.3,0.5], 5 in [0.5,0.7]) gets 0.5 (the free 0.2 to the unsafe 4),
    optimistically 0.7; state 3 (east: 2 in [0.1,0.2], 5 in [0.8,0.9]) gets 0.8 / 0.9; state
    0 gets 0 (no goal in one step). Two steps left, state 0: east (0 and 1 in [0.4,0.6])
    gives 0.4 * 0.5 + 0.4 * 0 + the free 0.2 to state 0 (value 0) = 0.2, optimistically
    0.6 * 0.7 = 0.42; south (3 in [0.7,0.9], 4 in [0.1,0.3]) gives 0.7 * 0.8 = 0.56 (the free
    0.2 to 4), optimistically 0.9 * 0.9 = 0.81. So V(0) = 0.56 by south, U(0) = 0.81.
    """
    pm = read_prism(DATA / "robot6.tra")
    assert pm.absorbing == 3 and pm.action_names == {0: "east", 1: "south"}
    sol = solve(pm.imdp, 2)
    assert sol.lower.tolist() == pytest.approx([0.56, 0.5, 0.0, 0.8, 0.0, 1.0], abs=1e-12)
    assert sol.upper.tolist() == pytest.approx([0.81, 0.7, 0.0, 0.9, 0.0, 1.0], abs=1e-12)
    assert sol.policy[0, 0] == 1  # south



def test_comment_lines_anywhere_are_ignored_and_lines_still_count(tmp_path):
    strip = [line for line in (DATA / "robot6.tra").read_text().splitlines(keepends=True)
             if not line.startswith("#")]
    plain = read_prism(write_model(tmp_path / "plain", "".join(strip), "".join(
        line for line in (DATA / "robot6.lab").read_text().splitlines(keepends=True)
        if not line.startswith("#"))))
    pm = read_prism(DATA / "robot6.tra")
    for key in ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols", "lo", "hi",
                "goal", "avoid"):
        assert np.array_equal(getattr(plain.imdp, key), getattr(pm.imdp, key)), key
    # Comments between body lines and in the .lab; errors still name the file's own line.
    tra = write_model(tmp_path / "c", "# head\n3 1 2\n# a comment\n  # indented\n"
                      "0 0 1 [0.3,0.6] a\n0 0 2 [0.4,1.5] a\n",
                      '# Labels\n0="init" 1="goal"\n# x\n0: 0\n')
    with pytest.raises(InputError) as err:
        read_prism(tra, avoid_label=None)
    assert str(err.value) == f"{tra}:6: bounds [0.4,1.5] are not an interval inside [0, 1] " \
        "(bound > 1)"
    tra = write_model(tmp_path / "d", GOOD, '# Labels\n0="init" 1="reached"\n0: 0\n')
    with pytest.raises(InputError) as err:
        read_prism(tra, avoid_label=None)
    assert str(err.value) == (f"{tra.with_suffix('.lab')}:2: no label 'goal' (the goal label); "
                              "labels in this file: init, reached")
