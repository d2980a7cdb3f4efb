"""Foreign model readers (PRISM explicit .tra/.lab/.sta incl. the IDTMC format, Storm DRN):
the peer corpus of ../shared/peer_models read exactly (compared with a naive line-by-line
reading of the same files and with their headers), labels, initial states, .sta variables, the
documented values reproduced by an independent brute-force checker, exact FILE:LINE messages
for malformed files, and write -> read round trips."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.errors import InputError
from mtimdp_cli.imdp import IMDP
from mtimdp_cli.solvers import drn_read, prism_fast
from mtimdp_cli.solvers.drn_read import read_drn
from mtimdp_cli.solvers.foreign import ForeignModel, read_model
from mtimdp_cli.solvers.prism_meta import pctl_horizon, read_sta
from mtimdp_cli.solvers.prism_read import read_prism
from mtimdp_cli.spec.pctl import evaluate, parse_property

from .brute_force import brute_force_globally, brute_force_values, row_vertices
from .peer_values import PEER_MODELS, PEER_VALUES


@pytest.fixture
def peer() -> Path:
    if not PEER_MODELS.is_dir():
        pytest.skip(f"the peer corpus is not there ({PEER_MODELS})")
    return PEER_MODELS


# --------------------------------------------------------------------------------------------
# Naive readings (line by line, in Python): what the fast readers must agree with
# --------------------------------------------------------------------------------------------

def _interval(text: str) -> tuple[float, float]:
    text = text.strip()
    if text.startswith("["):
        lo, hi = text[1:-1].split(",")
        return float(lo), float(hi)
    return float(text), float(text)


def naive_tra(path: Path) -> tuple[tuple[int, ...], dict]:
    """Header numbers and {state: {choice: (label, {dst: (lo, hi)})}}."""
    lines = [ln.split() for ln in path.read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    header = tuple(int(x) for x in lines[0])
    model: dict = {}
    for f in lines[1:]:
        if len(header) == 2:  # a Markov chain: one choice, its line labels dropped
            src, dst, p, label = int(f[0]), int(f[1]), f[2], ""
            ch = 0
        else:
            src, ch, dst, p = int(f[0]), int(f[1]), int(f[2]), f[3]
            label = f[4] if len(f) > 4 else ""
        model.setdefault(src, {}).setdefault(ch, [label, {}])[1][dst] = _interval(p)
    return header, model


def naive_lab(path: Path, n: int) -> dict[str, list[int]]:
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    names = dict(re.findall(r'(\d+)="([^"]*)"', lines[0]))
    out = {name: [] for name in names.values()}
    for ln in lines[1:]:
        if ln.strip():
            s, rest = ln.split(":")
            for i in rest.split():
                out[names[i]].append(int(s))
    return out


def naive_drn(path: Path) -> tuple[dict, dict, dict[str, list[int]]]:
    """Header values, {state: {choice: (name, {dst: (lo, hi)})}}, labels."""
    header, model, labels = {}, {}, {}
    lines = path.read_text().splitlines()
    i = 0
    while lines[i].strip() != "@model":
        ln = lines[i].strip()
        if ln in ("@nr_states", "@nr_choices"):
            header[ln] = int(lines[i + 1])
            i += 1
        elif ln.startswith("@type:"):
            header["@type"] = ln[6:].strip()
        i += 1
    state = choice = None
    for ln in lines[i + 1:]:
        ln = ln.strip()
        if not ln or ln.startswith("//"):
            continue
        if ln.startswith("state "):
            words = re.sub(r"\[[^\]]*\]", " ", ln).split()  # rewards dropped
            state, choice = int(words[1]), -1
            model[state] = {}
            for lab in words[2:]:
                labels.setdefault(lab, []).append(state)
        elif ln.startswith("action "):
            choice += 1
            name = ln.split()[1]
            model[state][choice] = ["" if name == "__NOLABEL__" else name, {}]
        else:
            dst, value = ln.split(":")
            model[state][choice][1][int(dst)] = _interval(value)
    return header, model, labels


def canonical_naive(model: dict, dtmc: bool = False) -> dict[int, list]:
    """{state: sorted [(name, ((dst, lo, hi), ...))]}, the states whose only choice is a sure
    self-loop (read as states without a choice) left out."""
    out = {}
    for s, choices in model.items():
        if len(choices) == 1:
            (ch, (label, succ)), = choices.items()
            if list(succ) == [s] and succ[s] == (1.0, 1.0):
                continue
        out[s] = sorted(((f"#{ch}" if dtmc or not label else label,
                          tuple((d, lo, hi) for d, (lo, hi) in sorted(succ.items())))
                         for ch, (label, succ) in choices.items()))
    return out


def canonical_model(imdp: IMDP, names: dict[int, str]) -> dict[int, list]:
    out = {}
    for s in range(imdp.n_states):
        choices = []
        for c in range(int(imdp.state_ptr[s]), int(imdp.state_ptr[s + 1])):
            r = int(imdp.choice_row[c])
            a, b = int(imdp.row_ptr[r]), int(imdp.row_ptr[r + 1])
            entries = tuple((int(d), float(lo), float(hi)) for d, lo, hi in zip(
                imdp.cols[a:b], imdp.lo[a:b], imdp.hi[a:b]))
            choices.append((names[int(imdp.choice_action[c])], entries))
        if choices:
            out[s] = sorted(choices)
    return out


def mask_lists(labels: dict[str, np.ndarray]) -> dict[str, list[int]]:
    return {k: np.flatnonzero(v).tolist() for k, v in labels.items()}


# --------------------------------------------------------------------------------------------
# The peer corpus
# --------------------------------------------------------------------------------------------

TRA_MODELS = ["prism_robot_export/robot.tra", "prism_robot_d0.25/robot.tra",
              "prism_coin2_int/coin2_int.tra", "prism_mdp_deadlocks/mdp-deadlocks.tra",
              "prism_idtmc_export/dtmc_pctl.tra"]
DRN_MODELS = ["storm/tiny-01.drn", "storm/tiny-03.drn", "storm/tiny-04.drn",
              "storm/tiny-05.drn"]

#: From the files' headers: states, choices, transitions, and what is read: choices and
#: transitions (the sure self-loops that are a state's only choice are not), states without a
#: choice, the initial states, the kind.
COUNTS = {
    "prism_robot_export/robot.tra": ((6, 10, 17), 8, 15, 2, [0], "imdp"),
    "prism_robot_d0.25/robot.tra": ((6, 10, 17), 8, 15, 2, [0], "imdp"),
    "prism_coin2_int/coin2_int.tra": ((272, 400, 492), 392, 484, 8, [120], "imdp"),
    "prism_mdp_deadlocks/mdp-deadlocks.tra": ((6, 3, 5), 3, 5, 3, [0], "mdp"),
    "prism_idtmc_export/dtmc_pctl.tra": ((6, 9), 4, 7, 2, [0], "idtmc"),
    "storm/tiny-01.drn": ((3, 3, 4), 1, 2, 2, [0], "drn-imdp"),
    "storm/tiny-03.drn": ((3, 4, 6), 2, 4, 2, [0], "drn-imdp"),
    "storm/tiny-04.drn": ((5, 8, 12), 6, 10, 2, [0], "drn-imdp"),
    "storm/tiny-05.drn": ((3, 3, 4), 1, 2, 2, [2], "drn-imdp"),  # the initial state is 2
}


@pytest.mark.parametrize("name", TRA_MODELS + DRN_MODELS)
def test_counts_against_the_file_headers(peer, name):
    m = read_model(peer / name)
    header, n_choices, n_transitions, absorbing, initial, kind = COUNTS[name]
    imdp = m.imdp
    assert isinstance(m, ForeignModel) and m.path == peer / name and m.kind == kind
    assert imdp.n_states == header[0]
    text = (peer / name).read_text()
    if name.endswith(".drn"):
        h = dict(re.findall(r"(@nr_states|@nr_choices)\s*\n\s*(\d+)", text))
        assert (int(h["@nr_states"]), int(h["@nr_choices"])) == header[:2]
        assert len(re.findall(r"^\s*\d+\s*:", text, re.M)) == header[2]
    else:
        first = next(ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#"))
        assert tuple(int(x) for x in first.split()) == header
    # What is not read: the only-choice sure self-loops, one choice and one transition each.
    dropped = absorbing - int(np.sum([m.labels.get("deadlock", np.zeros(1, bool))]))
    assert imdp.n_choices == n_choices and imdp.n_transitions == n_transitions
    if len(header) == 3:
        assert header[1] - n_choices == header[2] - n_transitions == dropped
    assert m.absorbing == absorbing == int(np.sum(np.diff(imdp.state_ptr) == 0))
    assert np.flatnonzero(m.initial).tolist() == initial
    assert not imdp.goal.any() and not imdp.avoid.any()


@pytest.mark.parametrize("name", TRA_MODELS)
def test_prism_models_match_a_naive_reading(peer, name):
    m = read_model(peer / name)
    header, model = naive_tra(peer / name)
    assert canonical_model(m.imdp, m.action_names) == canonical_naive(model, len(header) == 2)
    assert mask_lists(m.labels) == naive_lab((peer / name).with_suffix(".lab"), header[0])
    assert np.array_equal(m.initial, m.labels["init"])


@pytest.mark.parametrize("name", DRN_MODELS)
def test_drn_models_match_a_naive_reading(peer, name):
    m = read_model(peer / name)
    header, model, labels = naive_drn(peer / name)
    assert m.imdp.n_states == header["@nr_states"] == len(model)
    assert canonical_model(m.imdp, m.action_names) == canonical_naive(model)
    assert mask_lists(m.labels) == labels
    assert m.variables == {}


def test_tiny_05_starts_in_state_2(peer):
    m = read_model(peer / "storm/tiny-05.drn")
    assert np.flatnonzero(m.initial).tolist() == [2]
    assert mask_lists(m.labels) == {"target": [0], "init": [2]}
    c = int(m.imdp.state_ptr[2])
    r = int(m.imdp.choice_row[c])
    a, b = m.imdp.row_ptr[r], m.imdp.row_ptr[r + 1]
    assert m.imdp.cols[a:b].tolist() == [0, 1]
    assert m.imdp.lo[a:b].tolist() == [0.3, 0.4] and m.imdp.hi[a:b].tolist() == [0.4, 0.9]


def test_tiny_04_rewards_before_and_after_the_labels(peer):
    # "state 0 init [1]" and "state 1 [1]": reward groups, not labels.
    m = read_model(peer / "storm/tiny-04.drn")
    assert sorted(m.labels) == ["init", "target"]
    assert np.diff(m.imdp.state_ptr).tolist() == [1, 2, 3, 0, 0]
    assert m.action_names == {0: "0", 1: "1", 2: "2"}


def test_idtmc_is_one_choice_per_state(peer):
    m = read_model(peer / "prism_idtmc_export/dtmc_pctl.tra")
    assert m.kind == "idtmc" and m.one_choice
    # States 3 and 4 loop surely on themselves: no choice; the others one, unlabelled.
    assert np.diff(m.imdp.state_ptr).tolist() == [1, 1, 1, 0, 0, 1]
    assert m.action_names == {0: "#0"} and m.absorbing == 2
    assert mask_lists(m.labels) == {"init": [0], "deadlock": []}
    assert list(m.variables) == ["s"] and m.variables["s"].tolist() == list(range(6))
    assert m.variables["s"].dtype == np.int64
    # Its intervals are points; state 1's row (the line label 'r' of state 2 is dropped).
    assert canonical_model(m.imdp, m.action_names)[1] == [
        ("#0", ((0, 0.5, 0.5), (2, 0.25, 0.25), (4, 0.25, 0.25)))]


def test_mdp_deadlocks_have_no_choice(peer):
    m = read_model(peer / "prism_mdp_deadlocks/mdp-deadlocks.tra")
    assert m.kind == "mdp" and m.one_choice  # (an MDP with one choice where there is one)
    assert np.flatnonzero(np.diff(m.imdp.state_ptr) == 0).tolist() == [2, 3, 5]
    assert mask_lists(m.labels)["deadlock"] == [2, 3, 5]
    assert m.variables == {}  # no .sta beside it


def test_coin2_int_variables(peer):
    m = read_model(peer / "prism_coin2_int/coin2_int.tra")
    assert list(m.variables) == ["counter", "pc1", "coin1", "pc2", "coin2"]
    rows = [ln.split(":")[1].strip("()").split(",") for ln in
            (peer / "prism_coin2_int/coin2_int.sta").read_text().splitlines()[2:]]
    table = np.array(rows, dtype=np.int64)
    assert table.shape == (272, 5)
    for j, name in enumerate(m.variables):
        assert m.variables[name].tolist() == table[:, j].tolist()
    assert [int(m.variables[v][120]) for v in m.variables] == [6, 0, 0, 0, 0]  # initial
    assert [int(m.variables[v][271]) for v in m.variables] == [11, 3, 1, 3, 1]
    assert "sta" in m.timings


@pytest.mark.parametrize("row", PEER_VALUES, ids=lambda r: f"{r.model}:{r.prop}")
def test_documented_values_by_brute_force(peer, row):
    """Reader + parser + an independent checker reproduce every documented value."""
    m = read_model(peer / row.model)
    p = parse_property(row.prop)
    n = m.imdp.n_states
    left = evaluate(p.left, m.labels, m.variables, n)
    if p.kind == "globally":  # pragma: no cover - the table has none
        values = brute_force_globally(m.imdp, p.controller, p.nature, left, p.bound)
    else:
        target = evaluate(p.right, m.labels, m.variables, n)
        values = brute_force_values(m.imdp, p.controller, p.nature, target, ~left & ~target,
                                    p.bound, tol=row.tol / 100)
    (init,) = np.flatnonzero(m.initial)
    assert abs(values[init] - row.value) <= row.tol


def test_the_drn_files_as_storm_reads_them(peer):
    stormpy = pytest.importorskip("stormpy")
    for name in ("tiny-01", "tiny-03", "tiny-05"):  # (Storm 1.10+ refuses tiny-04's "[1]")
        sm = stormpy.build_model_from_drn[stormpy.Interval](str(peer / f"storm/{name}.drn"))
        m = read_drn(peer / f"storm/{name}.drn")
        assert (sm.nr_states, list(sm.initial_states)) == (
            m.imdp.n_states, np.flatnonzero(m.initial).tolist())
        assert set(sm.labeling.get_labels()) == set(m.labels)
        theirs = {}
        for s in sm.states:
            rows = [tuple((t.column, t.value.lower(), t.value.upper()) for t in a.transitions)
                    for a in s.actions]
            if not (len(rows) == 1 and rows[0] == ((s.id, 1.0, 1.0),)):
                theirs[s.id] = sorted(rows)
        ours = {s: sorted(e for _, e in ch)
                for s, ch in canonical_model(m.imdp, m.action_names).items()}
        assert ours == theirs


# --------------------------------------------------------------------------------------------
# Malformed DRN files: FILE:LINE messages
# --------------------------------------------------------------------------------------------

HEAD = "@type: MDP\n@value_type: double-interval\n@parameters\n\n@reward_models\n\n"
GOOD_DRN = (HEAD + "@nr_states\n2\n@nr_choices\n2\n@model\nstate 0 init\n\taction a\n"
            "\t\t0 : [0.4, 0.9]\n\t\t1 : [0.1, 0.6]\n\taction b\n\t\t1 : 1\nstate 1 goal\n")
# Line numbers of GOOD_DRN: 7 @nr_states (8 its number), 9 @nr_choices (10), 11 @model,
# 12 state 0, 13 action a, 14-15 its transitions, 16 action b, 17 its transition, 18 state 1.


def write(tmp_path: Path, text: str, name: str = "m.drn") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_drn(tmp_path):
    m = read_drn(write(tmp_path, GOOD_DRN))
    assert m.kind == "drn-imdp" and m.action_names == {0: "a", 1: "b"}
    assert canonical_model(m.imdp, m.action_names) == {
        0: [("a", ((0, 0.4, 0.9), (1, 0.1, 0.6))), ("b", ((1, 1.0, 1.0),))]}
    assert mask_lists(m.labels) == {"init": [0], "goal": [1]}


def _replace(old: str, new: str) -> str:
    assert old in GOOD_DRN
    return GOOD_DRN.replace(old, new, 1)


BAD_DRN = [
    (_replace("0 : [0.4, 0.9]", "0 : [0.4; 0.9]"), 14,
     "bad interval in '0 : [0.4; 0.9]': expected [lo, hi]"),
    (_replace("0 : [0.4, 0.9]", "0 : [0.4, 0.9"), 14,
     "bad interval in '0 : [0.4, 0.9': expected [lo, hi]"),
    (_replace("0 : [0.4, 0.9]", "0 : [0.4, 0.9, 1]"), 14,
     "bad interval in '0 : [0.4, 0.9, 1]': expected [lo, hi]"),
    (_replace("0 : [0.4, 0.9]", "0 : (0.4, 0.9]"), 14,
     "open interval bounds ( ) are not supported: '0 : (0.4, 0.9]'"),
    (_replace("0 : [0.4, 0.9]", "0 : [0.4, x]"), 14,
     "bad interval in '0 : [0.4, x]': expected [lo, hi]"),
    (_replace("1 : 1\n", "1 : 1e\n"), 17, "bad probability in '1 : 1e': expected a number or "
     "[lo, hi]"),
    (_replace("1 : 1\n", "1 : 1-2\n"), 17, "bad probability in '1 : 1-2': expected a number or "
     "[lo, hi]"),
    (_replace("1 : 1\n", "1 1\n"), 17, "expected 'successor : probability' or 'successor : "
     "[lo, hi]' (or a 'state' / 'action' line), got '1 1'"),
    (_replace("1 : 1\n", "x : 1\n"), 17, "the successor must be a non-negative integer state: "
     "'x : 1'"),
    (_replace("1 : 1\n", "-1 : 1\n"), 17, "the successor must be a non-negative integer state: "
     "'-1 : 1'"),
    (_replace("1 : 1\n", "2 : 1\n"), 17, "successor state 2 out of range 0..1 (header: 2 "
     "states)"),
    (_replace("1 : 1\n", "1 : 1.5\n"), 17, "bounds [1.5,1.5] are not an interval inside [0, 1] "
     "(bound > 1)"),
    (_replace("0 : [0.4, 0.9]", "0 : [0.9, 0.4]"), 14, "bounds [0.9,0.4] are not an interval "
     "inside [0, 1] (lower bound > upper bound)"),
    (_replace("1 : [0.1, 0.6]", "0 : [0.1, 0.6]"), 15, "successor 0 listed twice in choice 0 of "
     "state 0"),
    (_replace("1 : [0.1, 0.6]", "1 : [0.7, 0.8]"), 14, "choice 0 of state 0 is infeasible: sum "
     "of lower bounds 1.1, sum of upper bounds 1.7 (need sum lo <= 1 <= sum hi)"),
    (_replace("@model\n", ""), 11, "no @model line before the states (the header must end with "
     "'@model')"),
    (HEAD + "@nr_states\n2\n", 8, "no @model line: the header must end with '@model' followed "
     "by the states"),
    (_replace("@value_type: double-interval", "@value_type: float"), 2,
     "unknown @value_type 'float': expected double or double-interval"),
    (_replace("@value_type: double-interval", "@value_type: rational"), 2,
     "@value_type: rational is not supported: expected double or double-interval"),
    (_replace("@type: MDP", "@type: CTMC"), 1, "@type: CTMC is not supported: expected MDP or "
     "DTMC"),
    (_replace("@type: MDP", "@type: IMDP"), 1, "unknown @type 'IMDP': expected MDP or DTMC"),
    (_replace("@type: MDP\n", ""), 10, "no @type before @model"),
    (_replace("@type: MDP\n", "@type: MDP\n@type: MDP\n"), 2, "@type declared twice"),
    (_replace("@parameters\n\n", "@parameters\np q\n"), 4, "parametric models are not supported "
     "(parameters 'p q')"),
    (_replace("@parameters\n\n", "@placeholders\n$0 : 0.5\n"), 3, "@placeholders are not "
     "supported (Storm writes them for parametric models)"),
    (_replace("@nr_states\n2", "@nr_states\ntwo"), 8, "@nr_states: expected a positive integer on "
     "the next line, got 'two'"),
    (_replace("@nr_states\n2", "@nr_states\n0"), 8, "@nr_states: expected a positive integer on "
     "the next line, got '0'"),
    (_replace("@nr_states\n2", "@nr_states\n5000"), 8, "@nr_states says 5000 states, more than "
     "the @model section can describe (88 bytes)"),
    (_replace("@nr_states\n2", "@nr_states\n3"), 8, "@nr_states says 3 states, the @model section "
     "lists 2"),
    (_replace("@nr_states\n2", "@nr_states\n1"), 18, "more states than @nr_states (1)"),
    (_replace("@nr_choices\n2", "@nr_choices\n3"), 10, "@nr_choices says 3, the model has 2 "
     "actions"),
    (_replace("@reward_models\n", "@rewards\n"), 5, "unexpected line '@rewards' in the header: "
     "expected @type, @value_type, @parameters, @reward_models, @nr_states, @nr_choices or "
     "@model"),
    (_replace("state 1 goal", "state 2 goal"), 18, "state ids must be 0, 1, 2, ... in order: "
     "expected 1, got 2"),
    (_replace("state 1 goal", "state one goal"), 18, "the state id must be a non-negative "
     "integer: 'state one goal'"),
    (_replace("state 1 goal", "state"), 18, "expected 'state ID [rewards] labels...', got "
     "'state'"),
    (_replace("state 1 goal", "state 1 [1 goal"), 18, "expected one group of rewards [r1, ...] "
     "at most (then the labels): 'state 1 [1 goal'"),
    (_replace("state 1 goal", 'state 1 "go al'), 18, "bad label (an unbalanced double quote?): "
     "'state 1 \"go al'"),
    (_replace("\taction a\n", ""), 13, "transition before any 'action' line of state 0"),
    (_replace("\taction b\n\t\t1 : 1\n", "\taction b\n"), 16, "action 'b' of state 0 has no "
     "transition"),
    (_replace("\taction b\n", "\taction\n"), 16, "expected 'action NAME [rewards]', got 'action'"),
    (_replace("\taction b\n", "\taction b c\n"), 16, "expected 'action NAME [rewards]', got "
     "'action b c'"),
    (_replace("@value_type: double-interval", "@value_type: double"), 14, "an interval in a "
     "model with @value_type: double (write @value_type: double-interval): '0 : [0.4, 0.9]'"),
    (HEAD + "@nr_states\n1\n@model\n", 8, "@nr_states says 1 states, more than the @model "
     "section can describe (0 bytes)"),
    (HEAD + "@nr_states\n1\n@model\n// nothing\n", 9, "@nr_states says 1 states, the @model "
     "section lists none"),
    (HEAD + "@nr_states\n1\n@model\n\taction a\n", 10, "expected 'state 0' first after @model, "
     "got 'action a'"),
]


@pytest.mark.parametrize("text, line, message", BAD_DRN)
def test_malformed_drn_names_file_and_line(tmp_path, text, line, message):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_drn(path)
    assert str(err.value) == f"{path}:{line}: {message}"


def test_drn_details(tmp_path):
    # Comments, blank lines, spaces instead of tabs, rewards on states and actions, a point
    # value in an interval file, __NOLABEL__, quoted labels, CRLF line ends, no final newline.
    text = ("// Exported by storm\n// Original model type: MDP\n@type: MDP\n"
            "@value_type: double-interval\n@parameters\n\n@reward_models\nr1 r2\n"
            "@nr_states\n3\n@nr_choices\n4\n@model\n"
            "state 0 [1, 2] init \"my label\" x\n//[s=0]\n  action __NOLABEL__ [3, 4]\n"
            "    1 : 0.5\n    2:[0.5,0.5]\n\n"
            "state 1 x [0]\naction go\n  1 : [1, 1]\naction stay\n 0 : [1,1]\n"
            "state 2 \"a b\" \"c\"\r\n\taction 0\r\n\t\t2 : [1, 1]")
    m = read_drn(write(tmp_path, text))
    assert mask_lists(m.labels) == {"init": [0], "my label": [0], "x": [0, 1], "a b": [2],
                                    "c": [2]}
    assert canonical_model(m.imdp, m.action_names) == {
        0: [("#0", ((1, 0.5, 0.5), (2, 0.5, 0.5)))],
        1: [("go", ((1, 1.0, 1.0),)), ("stay", ((0, 1.0, 1.0),))]}
    assert m.absorbing == 1  # state 2's only choice: a sure self-loop


def test_drn_dtmc(tmp_path):
    text = ("@type: DTMC\n@value_type: double\n@parameters\n\n@nr_states\n3\n@model\n"
            "state 0 init\n\taction 0\n\t\t1 : 0.5\n\t\t2 : 0.5\n"
            "state 1\n\t\t1 : 1\n"  # no action line: fine for a DTMC
            "state 2 done\n")
    m = read_drn(write(tmp_path, text))
    assert m.kind == "drn-dtmc" and m.action_names == {0: "#0"}
    assert np.diff(m.imdp.state_ptr).tolist() == [1, 0, 0]
    bad = text.replace("state 1\n", "state 1\n\taction 0\n\t\t0 : 1\n\taction 1\n")
    with pytest.raises(InputError) as err:
        read_drn(write(tmp_path, bad))
    assert str(err.value).endswith(":15: state 1 has a second action: a DTMC state has one")
    # Storm's default without @value_type: doubles.
    m = read_drn(write(tmp_path, text.replace("@value_type: double\n", "")))
    assert m.kind == "drn-dtmc"


def test_drn_errors_in_later_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(drn_read, "_LINES_PER_CHUNK", 3)
    m = read_drn(write(tmp_path, GOOD_DRN))
    assert canonical_model(m.imdp, m.action_names) == {
        0: [("a", ((0, 0.4, 0.9), (1, 0.1, 0.6))), ("b", ((1, 1.0, 1.0),))]}
    assert mask_lists(m.labels) == {"init": [0], "goal": [1]}
    for text, line, message in BAD_DRN:
        path = write(tmp_path, text)
        with pytest.raises(InputError) as err:
            read_drn(path)
        assert str(err.value) == f"{path}:{line}: {message}"


def test_drn_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_drn(tmp_path / "none.drn")


# --------------------------------------------------------------------------------------------
# Round trips: a DRN / DTMC text written here, read back
# --------------------------------------------------------------------------------------------

PROB = st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0, 0.3])


@st.composite
def models(draw) -> tuple[int, dict, dict[str, list[int]]]:
    """{state: [(name, {dst: (lo, hi)})]} with feasible rows (lo summing to <= 1 <= hi)."""
    n = draw(st.integers(1, 6))
    model = {}
    for s in range(n):
        choices = []
        for c in range(draw(st.integers(0, 3))):
            succ = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=4, unique=True))
            k = len(succ)
            mids = [1.0 / k] * k
            rows = {}
            for d, mid in zip(succ, mids):
                lo = max(0.0, mid - draw(PROB) / 4)
                hi = min(1.0, mid + draw(PROB) / 4)
                rows[d] = (lo, hi)
            if abs(sum(lo for lo, _ in rows.values()) - 1) < 1e-12 and draw(st.booleans()):
                rows = {d: (lo, lo) for d, (lo, _) in rows.items()}
            choices.append((draw(st.sampled_from(["go", "stay", "a1", "__NOLABEL__"])) + f"_{c}"
                            if draw(st.booleans()) else "__NOLABEL__", rows))
        model[s] = choices
    labels = {name: sorted(draw(st.sets(st.integers(0, n - 1), max_size=n)))
              for name in draw(st.sets(st.sampled_from(["init", "goal", "bad", "x_1"]),
                                       max_size=3))}
    return n, model, labels


def drn_text(n: int, model: dict, labels: dict, draw_fmt) -> str:
    out = ["// written by the test", "@type: MDP", "@value_type: double-interval", "@parameters",
           "", "@reward_models", "", "@nr_states", str(n), "@nr_choices",
           str(sum(len(c) for c in model.values())), "@model"]
    for s in range(n):
        names = [k for k, v in labels.items() if s in v]
        reward = " [1.5]" if draw_fmt(st.booleans()) else ""
        out.append(f"state {s}{reward} " + " ".join(names))
        for name, rows in model[s]:
            indent = draw_fmt(st.sampled_from(["\t", "  ", ""]))
            out.append(f"{indent}action {name}")
            for d, (lo, hi) in rows.items():
                value = (f"{lo!r}" if lo == hi and draw_fmt(st.booleans()) else
                         f"[{lo!r}, {hi!r}]" if draw_fmt(st.booleans()) else f"[{lo!r},{hi!r}]")
                out.append(f"\t\t{d} : {value}")
    return "\n".join(out) + ("\n" if draw_fmt(st.booleans()) else "")


def expected_of(model: dict) -> dict:
    as_dict = {s: {c: ["" if name == "__NOLABEL__" else name, rows]
                   for c, (name, rows) in enumerate(choices)} for s, choices in model.items()}
    return canonical_naive({s: ch for s, ch in as_dict.items() if ch})


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(spec=models(), data=st.data())
def test_drn_round_trip(spec, data, tmp_path):
    n, model, labels = spec
    text = drn_text(n, model, labels, data.draw)
    m = read_drn(write(tmp_path, text))
    # (An unlabelled choice is named by its index in the state, "#<index>", in both.)
    assert canonical_model(m.imdp, m.action_names) == expected_of(model)
    assert mask_lists(m.labels) == {k: v for k, v in labels.items() if v}
    assert m.imdp.n_states == n


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(spec=models(), data=st.data())
def test_prism_dtmc_round_trip(spec, data, tmp_path):
    n, model, _ = spec
    chain = {s: choices[0][1] for s, choices in model.items() if choices}
    lines = [f"{s} {d} " + (f"{lo!r}" if lo == hi and data.draw(st.booleans()) else
                            f"[{lo!r},{hi!r}]") + (" r" if data.draw(st.booleans()) else "")
             for s, rows in sorted(chain.items()) for d, (lo, hi) in rows.items()]
    path = write(tmp_path, f"# Transitions (IDTMC)\n{n} {len(lines)}\n" + "\n".join(lines) + "\n",
                 "m.tra")
    (tmp_path / "m.lab").write_text('0="init" 1="deadlock"\n0: 0\n')
    m = read_model(path)
    want = canonical_naive({s: {0: ["", rows]} for s, rows in chain.items()}, dtmc=True)
    assert canonical_model(m.imdp, m.action_names) == want
    assert m.kind in ("dtmc", "idtmc") and m.one_choice
    assert np.flatnonzero(m.initial).tolist() == [0]


def test_the_projects_own_drn_export_reads_back(tmp_path):
    from mtimdp_cli.solvers.storm import export_drn

    from .rows import pool_model

    imdp = pool_model(3, [{0: (0.2, 0.5), 1: (0.5, 0.8)}, {2: (1.0, 1.0)}, {0: (0.4, 0.6),
                                                                            2: (0.4, 0.6)}],
                      [(0, 3, 0, None), (0, 7, 1, None), (1, 2, 2, None)], goal=(2,))
    path = export_drn(imdp, tmp_path / "m.drn")
    m = read_drn(path)
    assert canonical_model(m.imdp, m.action_names) == {
        0: [("a3", ((0, 0.2, 0.5), (1, 0.5, 0.8))), ("a7", ((2, 1.0, 1.0),))],
        1: [("a2", ((0, 0.4, 0.6), (2, 0.4, 0.6)))]}
    assert mask_lists(m.labels)["goal"] == [2]
    assert m.imdp.choice_action.tolist() == [3, 7, 2]  # a<id> labels keep their number


# --------------------------------------------------------------------------------------------
# PRISM: the Markov chain format, .sta files, .pctl bounds, dispatch
# --------------------------------------------------------------------------------------------

DTMC_TRA = "3 4\n0 1 [0.4,0.6] a\n0 2 [0.4,0.6] b\n1 1 1\n2 0 1\n"
LAB = '0="init" 1="deadlock"\n0: 0\n'


def write_prism(tmp_path: Path, tra: str, lab: str = LAB) -> Path:
    path = write(tmp_path, tra, "m.tra")
    (tmp_path / "m.lab").write_text(lab)
    return path


def test_prism_dtmc(tmp_path):
    pm = read_prism(write_prism(tmp_path, DTMC_TRA), goal_label=None, avoid_label=None)
    assert pm.kind == "idtmc" and pm.action_names == {0: "#0"}
    assert canonical_model(pm.imdp, pm.action_names) == {
        0: [("#0", ((1, 0.4, 0.6), (2, 0.4, 0.6)))], 2: [("#0", ((0, 1.0, 1.0),))]}
    assert pm.absorbing == 1 and pm.initial.tolist() == [True, False, False]
    plain = read_prism(write_prism(tmp_path, "2 2\n0 1 0.5\n0 0 0.5\n"), goal_label=None,
                       avoid_label=None)
    assert plain.kind == "dtmc"


def test_prism_dtmc_is_not_tried_by_the_compiled_pass(tmp_path, monkeypatch):
    def refuse(buf, parts=None):
        raise AssertionError("the compiled pass knows the MDP format only")

    monkeypatch.setattr(prism_fast, "MIN_BYTES", 0)
    monkeypatch.setattr(prism_fast, "parse", refuse)
    pm = read_prism(write_prism(tmp_path, "# Transitions (IDTMC)\n\n" + DTMC_TRA),
                    goal_label=None, avoid_label=None)
    assert pm.imdp.n_choices == 2


BAD_DTMC = [
    ("3 4\n0 1 [0.4,0.6]\n0 2 [0.4,0.6] a b\n1 1 1\n2 0 1\n", 3,
     "expected 'src dst [lo,hi] action' (3 or 4 fields), got 5 fields: '0 2 [0.4,0.6] a b'"),
    ("3 4\n0 1 [0.4,0.6]\n0 x [0.4,0.6]\n1 1 1\n2 0 1\n", 3,
     "expected non-negative integers for source and successor state: '0 x [0.4,0.6]'"),
    ("3 4\n0 1 [0.4,0.6]\n2 0 1\n0 2 [0.4,0.6]\n1 1 1\n", 4,
     "lines are not sorted by source state: '0 ...' after '2 ...'"),
    ("3 4\n0 1 [0.4,0.6]\n0 1 [0.4,0.6]\n1 1 1\n2 0 1\n", 3,
     "successor 1 listed twice for state 0"),
    ("3 4\n0 1 [0.1,0.2]\n0 2 [0.1,0.2]\n1 1 1\n2 0 1\n", 2,
     "state 0 is infeasible: sum of lower bounds 0.2, sum of upper bounds 0.4 (need sum lo <= 1 "
     "<= sum hi)"),
    ("3 5\n0 1 [0.4,0.6]\n0 2 [0.4,0.6]\n1 1 1\n2 0 1\n", 1,
     "header says 5 transitions, the file has 4 transition lines"),
    ("3 4\n0 1 [0.4,0.6]\n0 3 [0.4,0.6]\n1 1 1\n2 0 1\n", 3,
     "successor state 3 out of range 0..2 (header: 3 states)"),
    ("3 4\n0 1 [0.4, 0.6]\n0 2 [0.4,0.6]\n1 1 1\n2 0 1\n", 2,
     "spaces inside brackets in '0 1 [0.4, 0.6]': write intervals as [lo,hi] without spaces"),
]


@pytest.mark.parametrize("text, line, message", BAD_DTMC)
def test_malformed_prism_dtmc_names_file_and_line(tmp_path, text, line, message):
    path = write_prism(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_model(path)
    assert str(err.value) == f"{path}:{line}: {message}"


def test_prism_mdp_without_goal_label(tmp_path):
    tra = "2 2 3\n0 0 1 [0.5,1] go\n0 0 0 [0,0.5] go\n0 1 1 1 stay\n"
    m = read_model(write_prism(tmp_path, tra, '0="init" 1="target"\n0: 0\n1: 1\n'))
    assert m.kind == "imdp" and m.action_names == {0: "go", 1: "stay"}
    assert mask_lists(m.labels) == {"init": [0], "target": [1]}
    # The old entry point still wants its goal label by default.
    with pytest.raises(InputError, match="no label 'goal'"):
        read_prism(tmp_path / "m.tra")


def test_read_sta(tmp_path):
    sta = write(tmp_path, "# States\n(x,b,y)\n0:(1,true,-1)\n1:(-20,false,3)\n\n2:(0,true,0)  \n",
                "m.sta")
    v = read_sta(sta, 3)
    assert list(v) == ["x", "b", "y"]
    assert v["x"].tolist() == [1, -20, 0] and v["b"].tolist() == [1, 0, 1]
    assert v["y"].tolist() == [-1, 3, 0] and v["x"].dtype == np.int64


BAD_STA = [
    ("(x,y\n0:(1,2)\n", 1, "bad header '(x,y': expected the variable names like (x,y)"),
    ("(x,x)\n0:(1,2)\n", 1, "variable 'x' named twice in the header"),
    ("# States\n(x,y)\n0:(1,2)\n1:(1)\n", 4, "expected 2 values (the header names 2 variables), "
     "got 1: '1:(1)'"),
    ("(x,y)\n0:(1,2)\n1:(1,2.5)\n", 3, "value '2.5' is not an integer or a boolean: "
     "'1:(1,2.5)'"),
    ("(x,y)\n0:(1,2)\n1:(1,yes)\n", 3, "value 'yes' is not an integer or a boolean: "
     "'1:(1,yes)'"),
    ("(x,y)\n0:(1,2)\n1 (1,2)\n", 3, "expected 'state:(value,...)', got '1 (1,2)'"),
    ("(x,y)\n0:(1,2)\n2:(1,2)\n", 3, "states must be listed as 0, 1, 2, ... in order: expected "
     "1, got 2"),
    ("(x,y)\n0:(1,2)\n", 1, "the file lists 1 states, the model has 2"),
    ("(x,y)\n0:(1,2)\n1:(1,2)\n2:(1,2)\n", 4, "the file lists 3 states, the model has 2"),
    ("# States\n\n", 1, "empty state file: expected a header like (x,y)"),
]


@pytest.mark.parametrize("text, line, message", BAD_STA)
def test_malformed_sta_names_file_and_line(tmp_path, text, line, message):
    sta = write(tmp_path, text, "m.sta")
    with pytest.raises(InputError) as err:
        read_sta(sta, 2)
    assert str(err.value) == f"{sta}:{line}: {message}"


def test_a_bad_sta_beside_a_tra_is_an_error(tmp_path):
    path = write_prism(tmp_path, DTMC_TRA)
    (tmp_path / "m.sta").write_text("(s)\n0:(0)\n1:(1)\n")
    with pytest.raises(InputError) as err:
        read_model(path)
    assert str(err.value) == f"{tmp_path / 'm.sta'}:1: the file lists 2 states, the model has 3"


def test_pctl_horizon_refuses_long_bounds(tmp_path):
    tra = write_prism(tmp_path, DTMC_TRA)
    pctl = tmp_path / "m.pctl"
    pctl.write_text('Pmaxmin=? [ F "goal" U<=1000000000000 "goal" ]\n')
    with pytest.raises(InputError) as err:
        pctl_horizon(tra)
    assert str(err.value) == (f"{pctl}: step bound 'U<=1000000000000' is too large (at most "
                              "999999999)")
    pctl.write_text('Pmaxmin=? [ !"unsafe" U<=0000000007 "goal" ]\n')
    assert pctl_horizon(tra) == 7
    pctl.write_text('Pmaxmin=? [ !"unsafe" U<=999999999 "goal" ]\n')
    assert pctl_horizon(tra) == 999_999_999
    pctl.write_text('Pmaxmin=? [ !"unsafe" U<=' + "1" * 5000 + ' "goal" ]\n')
    with pytest.raises(InputError, match=r"step bound 'U<=1{27}\.\.\.' is too large"):
        pctl_horizon(tra)


def test_read_model_dispatch_errors(tmp_path):
    with pytest.raises(InputError) as err:
        read_model(write(tmp_path, "x", "m.txt"))
    assert str(err.value) == (f"{tmp_path / 'm.txt'}: unknown model format '.txt': expected a "
                              "PRISM .tra (with its .lab beside it) or a Storm .drn file")
    (tmp_path / "n.tra").write_text(DTMC_TRA)
    with pytest.raises(InputError, match="the labels file n.lab is missing"):
        read_model(tmp_path / "n.tra")
    with pytest.raises(InputError, match="no such file"):
        read_model(tmp_path / "none.drn")


def test_brute_force_vertices():
    # {p : [0.1,0.5] x [0.2,0.6] x [0,1], sum 1}: vertices from the greedy fills.
    verts = row_vertices([0.1, 0.2, 0.0], [0.5, 0.6, 1.0])
    rounded = sorted({tuple(round(x, 12) for x in v) for v in verts})
    assert rounded == [(0.1, 0.2, 0.7), (0.1, 0.6, 0.3), (0.4, 0.6, 0.0), (0.5, 0.2, 0.3),
                       (0.5, 0.5, 0.0)]
    assert all(abs(sum(v) - 1) < 1e-12 for v in verts)


# --------------------------------------------------------------------------------------------
# Hostile or damaged files: one InputError (one line), never a traceback
# --------------------------------------------------------------------------------------------

STA = "# States\n(x,y)\n0:(1,2)\n1:(-3,true)\n2:(0,false)\n"
_ALPHABET = b" \t\n\r:[],()-+.e0123456789astion\"/@\x00\xff"


@st.composite
def damaged(draw, text: str) -> bytes:
    """``text`` with a few bytes deleted, inserted or duplicated."""
    b = bytearray(text.encode())
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(b)))
        op = draw(st.sampled_from(["del", "ins", "dup"]))
        if op == "del" and b:
            del b[min(i, len(b) - 1)]
        elif op == "ins":
            b.insert(i, draw(st.sampled_from(list(_ALPHABET))))
        else:
            j = draw(st.integers(0, len(b)))
            b[i:i] = b[min(i, j):max(i, j)][:20]
    return bytes(b)


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(drn=damaged(GOOD_DRN), tra=damaged(DTMC_TRA), sta=damaged(STA))
def test_damaged_files_give_one_line_input_errors(drn, tra, sta, tmp_path):
    (tmp_path / "m.sta").unlink(missing_ok=True)  # (the .tra is read without one)
    (tmp_path / "m.lab").write_text(LAB)
    for name, raw, read in (("m.drn", drn, read_drn), ("m.tra", tra, read_model),
                            ("m.sta", sta, lambda path: read_sta(path, 3))):
        path = tmp_path / name
        path.write_bytes(raw)
        try:
            read(path)
        except InputError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path))


def test_long_and_odd_fields(tmp_path):
    head = "@type: MDP\n@value_type: double-interval\n@parameters\n\n@nr_states\n2\n@model\n"
    zeros = "0" * 100_000
    # A very long number (read on its own, not by widening every field), a huge label.
    text = (head + "state 0 init " + "x" * 100_000 + "\n\taction a\n"
            f"\t\t0 : [0.{zeros}1, 0.5]\n\t\t1 : [0.5, 1.{zeros}]\n\t\t1 : 0.5\n"
            "state 1\n")
    with pytest.raises(InputError) as err:  # (1 listed twice: read, then checked)
        read_drn(write(tmp_path, text))
    assert str(err.value).endswith(":12: successor 1 listed twice in choice 0 of state 0")
    m = read_drn(write(tmp_path, text.replace("\t\t1 : 0.5\n", "")))
    assert m.imdp.lo.tolist() == [0.0, 0.5] and m.imdp.hi.tolist() == [0.5, 1.0]  # (underflow)
    assert sorted(len(k) for k in m.labels) == [4, 100_000]
    with pytest.raises(InputError) as err:
        read_drn(write(tmp_path, text.replace(f"1.{zeros}]", f"1.{zeros}x]")))
    assert re.search(r":11: bad interval in '1 : \[0\.5, 1\.0{60,}\.\.\.': expected \[lo, hi\]$",
                     str(err.value))


def test_prism_dtmc_in_chunks(tmp_path, monkeypatch):
    from mtimdp_cli.solvers import prism_read

    whole = read_model(write_prism(tmp_path, DTMC_TRA))
    monkeypatch.setattr(prism_read, "_LINES_PER_CHUNK", 2)  # the header in the first chunk only
    m = read_model(write_prism(tmp_path, "# Transitions (IDTMC)\n" + DTMC_TRA))
    assert canonical_model(m.imdp, m.action_names) == canonical_model(whole.imdp,
                                                                      whole.action_names)
    path = write_prism(tmp_path, DTMC_TRA.replace("2 0 1\n", "2 0 1 x y\n"))
    with pytest.raises(InputError) as err:
        read_model(path)
    assert str(err.value) == (f"{path}:5: expected 'src dst [lo,hi] action' (3 or 4 fields), got "
                              "5 fields: '2 0 1 x y'")
