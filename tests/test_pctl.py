"""The PRISM property parser (mtimdp_cli.spec.pctl): every query form of the peer corpus,
directions, PRISM's precedence, step bounds, exact error messages, hostile input (length,
nesting, huge numbers: a PropertyError, quickly, never a RecursionError), evaluation on label
and variable arrays, properties files, and format -> parse round trips."""

from __future__ import annotations

import pickle
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli.errors import InputError, MtimdpError
from mtimdp_cli.spec.pctl import (
    MAX_BOUND,
    MAX_DEPTH,
    MAX_LENGTH,
    And,
    Compare,
    Const,
    Iff,
    Implies,
    Label,
    Not,
    Or,
    Property,
    PropertyError,
    Var,
    evaluate,
    format_formula,
    format_property,
    parse_property,
    read_properties,
)

from .peer_values import PEER_VALUES

T = Const(True)
a, b, c = Label("a"), Label("b"), Label("c")


def cmp(left, op, right) -> Compare:
    return Compare(left, op, right)


def error_of(text: str) -> str:
    with pytest.raises(PropertyError) as err:
        parse_property(text)
    return str(err.value)


# --------------------------------------------------------------------------------------------
# The forms of the peer corpus (SOURCES.txt)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("prop", sorted({row.prop for row in PEER_VALUES}))
def test_every_property_of_the_peer_table_parses(prop):
    p = parse_property(prop)
    assert p.text == prop
    assert p.kind == "until" and p.right is not None
    assert (p.controller, p.nature) in {("max", "min"), ("max", "max"), ("min", "max"),
                                        ("min", "min")}


SOURCES_FORMS = [
    ('Pmaxmin=? [ F "target" ]', "max", "min", T, Label("target"), None),
    ('Pmaxmax=? [ F<=3 "target" ]', "max", "max", T, Label("target"), 3),
    ('Pminmax=? [ F "target" ]', "min", "max", T, Label("target"), None),
    ('Pminmin=? [ F<=3 "target" ]', "min", "min", T, Label("target"), 3),
    ('Pmaxmin=? [ F<=100 "finished" ]', "max", "min", T, Label("finished"), 100),
    ('Pmaxmin=? [ F "finished"&!"agree" ]', "max", "min", T,
     And((Label("finished"), Not(Label("agree")))), None),
    ('Pminmin=? [ F "finished"&"all_coins_equal_0" ]', "min", "min", T,
     And((Label("finished"), Label("all_coins_equal_0"))), None),
    ('Pmax=? [ F<=2 "deadlock" ]', "max", "min", T, Label("deadlock"), 2),
    ("P=? [ F<=0 s=2 ]", "max", "min", T, cmp("s", "=", 2), 0),
    ("P=? [ F<=10 s=2 ]", "max", "min", T, cmp("s", "=", 2), 10),
    ("P=? [ F s=2|s=4 ]", "max", "min", T, Or((cmp("s", "=", 2), cmp("s", "=", 4))), None),
    ("P=? [ s!=1 U<=1 s=3 ]", "max", "min", cmp("s", "!=", 1), cmp("s", "=", 3), 1),
    ("P=? [ s!=1 U<=8 s=3 ]", "max", "min", cmp("s", "!=", 1), cmp("s", "=", 3), 8),
    ("P=? [ s!=1 U s=3 ]", "max", "min", cmp("s", "!=", 1), cmp("s", "=", 3), None),
]


@pytest.mark.parametrize("text, controller, nature, left, right, bound", SOURCES_FORMS)
def test_the_documented_forms(text, controller, nature, left, right, bound):
    p = parse_property(text)
    assert (p.controller, p.nature, p.kind, p.left, p.right, p.bound) == (
        controller, nature, "until", left, right, bound)


@pytest.mark.parametrize("text, controller, nature, operator", [
    ('Pmaxmin=? [ F "a" ]', "max", "min", "maxmin"),
    ('Pmaxmax=? [ F "a" ]', "max", "max", "maxmax"),
    ('Pminmax=? [ F "a" ]', "min", "max", "minmax"),
    ('Pminmin=? [ F "a" ]', "min", "min", "minmin"),
    ('Pmax=? [ F "a" ]', "max", "min", "max"),  # robust: = Pmaxmin
    ('Pmin=? [ F "a" ]', "min", "max", "min"),  # robust: = Pminmax
    ('P=? [ F "a" ]', "max", "min", ""),  # one choice per state: nature pessimistic
    ('P max min =? [ F "a" ]', "max", "min", "maxmin"),  # PRISM's spaced forms
    ('P minmax=? [ F "a" ]', "min", "max", "minmax"),
    ('P min=? [ F "a" ]', "min", "max", "min"),
    ('P max max=?[F "a"]', "max", "max", "maxmax"),
])
def test_directions(text, controller, nature, operator):
    p = parse_property(text)
    assert (p.controller, p.nature, p.operator) == (controller, nature, operator)


def test_path_forms_and_bounds():
    assert parse_property('Pmax=? [ G "safe" ]') == Property(
        'Pmax=? [ G "safe" ]', "max", "min", "globally", Label("safe"), None, None, None, "max")
    p = parse_property('Pmax=? [ G<=4 s<2 ]')
    assert (p.kind, p.left, p.right, p.bound) == ("globally", cmp("s", "<", 2), None, 4)
    p = parse_property('Pmax=? [ !"bad" U<=7 "goal" ]')
    assert (p.kind, p.left, p.right, p.bound) == ("until", Not(Label("bad")), Label("goal"), 7)
    assert parse_property('Pmax=? [ F<4 s=2 ]').bound == 3  # discrete time: <K is <=K-1
    assert parse_property('Pmax=? [ F<1 "a" ]').bound == 0
    assert parse_property('Pmax=? [ F<=007 "a" ]').bound == 7
    assert parse_property(f'Pmax=? [ F<={MAX_BOUND} "a" ]').bound == MAX_BOUND
    assert parse_property('Pmax=? [ F<=000000000000000000001 "a" ]').bound == 1
    assert parse_property('Pmax=? [ F ("a") ]').right == a
    assert parse_property('Pmax=? [ (F "a") ]').right == a
    assert parse_property('Pmax=? [ (("a") U ("b")) ]').left == a
    assert parse_property('Pmax=? [ F true ]').right == T
    assert parse_property('Pmax=? [ F false ]').right == Const(False)


def test_names_semicolons_and_comments():
    p = parse_property('"reach": Pmax=? [ F "a" ];;')
    assert p.name == "reach" and p.right == a
    assert parse_property('Pmax=? [ F "a" ] // the goal').right == a
    assert parse_property('Pmax=? [ F\n  "a" ]').right == a
    assert parse_property('Pmax=? [ F\t"a" ]').right == a


# --------------------------------------------------------------------------------------------
# Precedence (PRISM: => loosest, then <=>, |, &, !, then = / !=, then < <= > >=)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("formula, expected", [
    ('!s=2', Not(cmp("s", "=", 2))),
    ('"a" | "b" & "c"', Or((a, And((b, c))))),
    ('"a" & "b" | "c"', Or((And((a, b)), c))),
    ('!"a" & "b"', And((Not(a), b))),
    ('!("a" & "b")', Not(And((a, b)))),
    ('"a" => "b" => "c"', Implies(a, Implies(b, c))),  # right-associative
    ('"a" => "b" | "c"', Implies(a, Or((b, c)))),
    ('"a" <=> "b" | "c"', Iff(a, Or((b, c)))),
    ('"a" => "b" <=> "c"', Implies(a, Iff(b, c))),
    ('"a" | "b" | "c"', Or((a, b, c))),
    ('("a" | "b") | "c"', Or((Or((a, b)), c))),
    ('s=2|s=4', Or((cmp("s", "=", 2), cmp("s", "=", 4)))),
    ('x<3 = y>=2', Iff(cmp("x", "<", 3), cmp("y", ">=", 2))),  # relational binds tighter
    ('x<3 != "a"', Not(Iff(cmp("x", "<", 3), a))),
    ('x=-1', cmp("x", "=", -1)),
    ('x<-1', cmp("x", "<", -1)),
    ('2<x', cmp(2, "<", "x")),
    ('x=y', cmp("x", "=", "y")),
    ('b', Var("b")),
    ('b=true', cmp("b", "=", 1)),
    ('false!=b', cmp(0, "!=", "b")),
    ('!!"a"', Not(Not(a))),
    ('1<2', T),  # constants fold
    ('3=4', Const(False)),
])
def test_precedence(formula, expected):
    assert parse_property(f"Pmax=? [ F {formula} ]").right == expected


def test_until_operands_take_the_whole_state_formulas():
    p = parse_property('Pmax=? [ !"a" | "b" U "c" & "b" ]')
    assert p.left == Or((Not(a), b)) and p.right == And((c, b))


# --------------------------------------------------------------------------------------------
# Errors: exact messages
# --------------------------------------------------------------------------------------------

ERRORS = [
    ('P>=0.5 [ F "a" ]', "only queries P...=? are supported, not a probability bound (P>=...) "
     "at position 2"),
    ('P<0.1 [ F "a" ]', "only queries P...=? are supported, not a probability bound (P<...) at "
     "position 2"),
    ('P=0.5 [ F "a" ]', "only queries P...=? are supported, not a probability bound (P=...) at "
     "position 2"),
    ('Pmax=? [ X "a" ]', "the next operator X is not supported at position 10"),
    ('Pmax=? [ "a" W "b" ]', "weak until W is not supported at position 14"),
    ('Pmax=? [ "a" R "b" ]', "release R is not supported at position 14"),
    ('Pmax=? [ F G "a" ]', "nested temporal operators are not supported (G inside another) at "
     "position 12"),
    ('Pmax=? [ F "a" U "b" ]', "nested temporal operators are not supported (F inside another) "
     "at position 10"),
    ('Pmax=? [ F "a" & F "b" ]', "temporal operator F inside a state formula is not supported "
     "(nested temporal operators) at position 18"),
    ('Pmax=? [ F P>0.5 [ F "a" ] ]', "nested P operators are not supported at position 12"),
    ('Pmax=? [ F Pmax=? [ F "a" ] ]', "nested Pmax operators are not supported at position 12"),
    ('R{"r"}max=? [ F "a" ]', "reward properties (R) are not supported at position 1"),
    ('Rmin=? [ F "a" ]', "reward properties (R) are not supported at position 1"),
    ('S=? [ "a" ]', "steady-state properties (S) are not supported at position 1"),
    ('E [ F "a" ]', "path quantifiers (E) are not supported at position 1"),
    ('filter(max, Pmax=? [ F "a" ])', "filter(...) is not supported at position 1"),
    ("const int k=100;", "constants ('const') are not supported: write the value into the "
     "property at position 1"),
    ('Pmax=? [ F<=k "a" ]', "the step bound must be an integer, got 'k' (constants are not "
     "supported) at position 13"),
    ('Pmax=? [ F<=1000000000000 "a" ]', "step bound 1000000000000 is too large (at most "
     "100000000) at position 13"),
    (f'Pmax=? [ F<={MAX_BOUND + 1} "a" ]', "step bound 100000001 is too large (at most "
     "100000000) at position 13"),
    ('Pmax=? [ F<=1.5 "a" ]', "expected an integer step bound, got '1.5' at position 13"),
    ('Pmax=? [ F>=2 "a" ]', "only upper step bounds (F<=K) are supported at position 11"),
    ('Pmax=? [ F[1,2] "a" ]', "only upper step bounds (F<=K) are supported at position 11"),
    ('Pmax=? [ F<0 "a" ]', "the step bound F<0 is empty (use F<=K) at position 12"),
    ('Pmax=? [ F s+1=2 ]', "arithmetic is not supported (compare a variable with an integer) at "
     "position 13"),
    ('Pmax=? [ F s<0.5 ]', "only integer constants are supported, got '0.5' at position 14"),
    ('Pmax=? [ F 3 ]', "a number is not a formula (compare it, e.g. s=2) at position 12"),
    ('Pmax=? [ F 3 & "a" ]', "a number is not a formula (compare it, e.g. s=2) at position 12"),
    ('Pmax=? [ F "a" < "b" ]', "cannot order formulas with '<' at position 16"),
    ('Pmax=? [ F 3 = "b" ]', "cannot compare a number with a formula ('=') at position 14"),
    ('Pmax=? [ F b < true ]', "cannot order booleans with '<' at position 14"),
    ('Pmax=? [ F "a" ? "b" : "c" ]', "the conditional operator ? : is not supported at "
     "position 16"),
    ('Pmax=? [ F f(1) ]', "functions are not supported (f(...)) at position 13"),
    ('Pmax=? [ "a" ]', "expected a path formula (F, G or U) inside [ ] at position 10"),
    ('Pmax=? [ F "a" ', "expected ']' after the path formula, got the end of the property at "
     "position 16"),
    ('Pmax=? [ F "a" ] extra', "expected the end of the property, got 'extra' at position 18"),
    ('Pmax=? [ F "a" {"init"} ]', "filters { } are not supported at position 16"),
    ('Pmax=? [ F "a ]', "unterminated label (a double quote without its closing one) at "
     "position 12"),
    ('Pmax=? [ F "" ]', 'empty label "" at position 12'),
    ('Pmax=? [ F # ]', "unexpected character '#' at position 12"),
    ('Pmax=? [ F ( "a" ]', "expected ')', got ']' at position 18"),
    ('Pmax=? [ F ]', "expected a state formula, got ']' at position 12"),
    ('Pmax [ F "a" ]', "expected '=?', got '[' at position 6"),
    ('Pmax=? F "a"', "expected '[' before the path formula, got 'F' at position 8"),
    ('Pfoo=? [ F "a" ]', "expected a query like Pmaxmin=? [ F \"goal\" ], got 'Pfoo' at "
     "position 1"),
    ('P maxminmax=? [ F "a" ]', "expected '=?', got 'maxminmax' at position 3"),
    ('P max max max=? [ F "a" ]', "expected '=?', got 'max' at position 11"),
    ('P max minmin=? [ F "a" ]', "unknown direction 'maxminmin': expected maxmin, maxmax, "
     "minmax, minmin, max or min at position 3"),
    ('P{"r"}=? [ F "a" ]', "P with a modifier or reward structure is not supported at "
     "position 2"),
    ("", "empty property at position 1"),
    ("   // nothing", "empty property at position 1"),
]


@pytest.mark.parametrize("text, message", ERRORS)
def test_errors_name_what_and_where(text, message):
    with pytest.raises(PropertyError) as err:
        parse_property(text)
    shown = text.strip()
    assert str(err.value) == f"property '{shown}': {message}"
    assert "\n" not in str(err.value)
    assert isinstance(err.value, MtimdpError)


def test_error_text_is_one_line_and_shortened():
    text = 'Pmax=? [ F\n"a" &\n' + '"b" & ' * 40 + ' ]'
    msg = error_of(text)
    assert "\n" not in msg
    assert msg.startswith("property 'Pmax=? [ F \"a\" & \"b\" & ") and "...': " in msg
    assert msg.endswith("expected a state formula, got ']' at position 259")


def test_property_error_pickles():
    with pytest.raises(PropertyError) as err:
        parse_property('Pmax=? [ X "a" ]')
    again = pickle.loads(pickle.dumps(err.value))
    assert str(again) == str(err.value) and again.position == 10


# --------------------------------------------------------------------------------------------
# Hostile input: refused up front, quickly, never a RecursionError
# --------------------------------------------------------------------------------------------

def quick_error(text: str, before_parse: bool = True) -> str:
    """The refusal of ``text``: given before the parser runs (no wall clock: the parser is
    replaced by one that fails the test if it is reached), or, for limits the parser itself
    checks (operator chains, huge numbers), by it."""
    from unittest import mock

    from mtimdp_cli.spec import pctl

    parser = mock.patch.object(pctl, "_Parser", side_effect=AssertionError("parsed")) \
        if before_parse else mock.MagicMock()
    with parser, pytest.raises(PropertyError) as err:
        parse_property(text)
    return str(err.value)


def test_ten_thousand_deep_parentheses():
    text = "(" * 10_000
    msg = quick_error(text)
    assert msg == f"property '{'(' * 77}...': nested deeper than 100 levels at position 101"
    inner = 'Pmax=? [ F ' + "(" * 4990 + '"a"' + ")" * 4990 + " ]"
    assert len(inner) <= MAX_LENGTH
    # The '[' of the query is level 1: the 100th parenthesis (position 111) is level 101.
    assert quick_error(inner).endswith("nested deeper than 100 levels at position 111")


def test_the_depth_limit_itself():
    # The '[' of the query is one level: 99 parentheses inside it are 100 levels.
    ok = 'Pmax=? [ F ' + "(" * (MAX_DEPTH - 1) + '"a"' + ")" * (MAX_DEPTH - 1) + " ]"
    assert parse_property(ok).right == a
    deep = 'Pmax=? [ F ' + "(" * MAX_DEPTH + '"a"' + ")" * MAX_DEPTH + " ]"
    assert quick_error(deep).endswith(f"nested deeper than {MAX_DEPTH} levels at position "
                                      f"{11 + MAX_DEPTH}")


@pytest.mark.parametrize("text", [
    'Pmax=? [ F ' + "!" * 5000 + '"a" ]',  # operator chains: no brackets, still nesting
    'Pmax=? [ F ' + " => ".join(['"a"'] * 1200) + ' ]',
    'Pmax=? [ F ' + "".join('"a" <=> ' for _ in range(1100)) + '"a" ]',
    'Pmax=? [ ' + "F " * 3000 + '"a" ]',
    'Pmax=? [ F ' + " = ".join(['"a"'] * 1500) + ' ]',
    'Pmax=? [ F ' + "(!" * 2000 + '"a"' + ")" * 2000 + ' ]',
])
def test_deep_operator_chains_are_refused(text):
    assert len(text) <= MAX_LENGTH
    assert f"nested deeper than {MAX_DEPTH} levels at position" in quick_error(text, False)


def test_long_flat_formulas_are_fine():
    text = 'Pmax=? [ F ' + " | ".join(f"s={i}" for i in range(1000)) + ' ]'
    assert len(text) <= MAX_LENGTH
    p = parse_property(text)
    assert isinstance(p.right, Or) and len(p.right.args) == 1000
    hash(p)  # no deep recursion anywhere
    repr(p)


def test_length_and_huge_numbers():
    msg = quick_error("x" * (MAX_LENGTH + 1))
    assert msg == f"property '{'x' * 77}...': longer than 10000 characters at position 10001"
    quick_error('Pmax=? [ F "' + "a" * MAX_LENGTH + '" ]')
    msg = quick_error('Pmax=? [ F<=' + "9" * 5000 + ' "a" ]', False)
    assert msg.endswith(f"step bound {'9' * 27}... is too large (at most 100000000) at "
                        "position 13")
    msg = quick_error('Pmax=? [ F s=' + "9" * 5000 + ' ]', False)
    assert msg.endswith(f"integer {'9' * 27}... is too large at position 14")


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet='PFGUX!&|()[]=?<>"a s 0123456789-:;{}', max_size=200))
def test_random_text_gives_a_property_or_a_property_error(text):
    try:
        parse_property(text)
    except PropertyError as exc:
        assert "\n" not in str(exc)


# --------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------

LABELS = {"a": np.array([1, 0, 1, 0], bool), "b": np.array([1, 1, 0, 0], bool)}
VARS = {"s": np.array([0, 1, 2, 3]), "x": np.array([-1, 0, 1, -1]), "f": np.array([0, 1, 1, 0])}


@pytest.mark.parametrize("formula, expected", [
    ('"a"', [1, 0, 1, 0]),
    ('!"a"', [0, 1, 0, 1]),
    ('"a" & "b"', [1, 0, 0, 0]),
    ('"a" | "b"', [1, 1, 1, 0]),
    ('"a" => "b"', [1, 1, 0, 1]),
    ('"a" <=> "b"', [1, 0, 0, 1]),
    ('"a" = "b"', [1, 0, 0, 1]),
    ('"a" != "b"', [0, 1, 1, 0]),
    ("s=2", [0, 0, 1, 0]),
    ("s!=1", [1, 0, 1, 1]),
    ("s>=2", [0, 0, 1, 1]),
    ("s<2", [1, 1, 0, 0]),
    ("s>2", [0, 0, 0, 1]),
    ("s<=2", [1, 1, 1, 0]),
    ("2<s", [0, 0, 0, 1]),
    ("x=-1", [1, 0, 0, 1]),
    ("x<s", [1, 1, 1, 1]),
    ("x=s", [0, 0, 0, 0]),
    ("s=2|s=3 & \"b\"", [0, 0, 1, 0]),
    ("!s=2", [1, 1, 0, 1]),
    ("f", [0, 1, 1, 0]),
    ("f=false", [1, 0, 0, 1]),
    ("true", [1, 1, 1, 1]),
    ("false", [0, 0, 0, 0]),
])
def test_evaluate(formula, expected):
    p = parse_property(f"Pmax=? [ F {formula} ]")
    got = evaluate(p.right, LABELS, VARS, 4)
    assert got.dtype == bool and got.tolist() == [bool(v) for v in expected]


def test_evaluate_errors_name_the_property_and_position():
    p = parse_property('Pmax=? [ "a" U "goal" ]')
    with pytest.raises(PropertyError) as err:
        evaluate(p.right, LABELS, VARS, 4)
    assert str(err.value) == ("property 'Pmax=? [ \"a\" U \"goal\" ]': unknown label \"goal\" "
                              "(labels: \"a\", \"b\") at position 16")
    p = parse_property("Pmax=? [ F s=1 & y>2 ]")
    with pytest.raises(PropertyError) as err:
        evaluate(p.right, LABELS, VARS, 4)
    assert str(err.value) == ("property 'Pmax=? [ F s=1 & y>2 ]': unknown variable 'y' "
                              "(variables: s, x, f) at position 18")
    with pytest.raises(PropertyError) as err:
        evaluate(p.right, LABELS, {}, 4)
    assert "unknown variable 's' (variables: none (no .sta file)) at position 12" in str(
        err.value)
    p = parse_property("Pmax=? [ F a ]")  # a label written without quotes
    with pytest.raises(PropertyError) as err:
        evaluate(p.right, LABELS, VARS, 4)
    assert str(err.value).endswith("unknown variable 'a' (variables: s, x, f); write \"a\" for "
                                   "the label at position 12")
    p = parse_property("Pmax=? [ F s ]")
    with pytest.raises(PropertyError) as err:
        evaluate(p.right, LABELS, VARS, 4)
    assert str(err.value).endswith("variable 's' is not boolean (values 0..3): compare it, e.g. "
                                   "s=1 at position 12")
    p = parse_property('Pmax=? [ F "a" ]')
    with pytest.raises(PropertyError, match=r'unknown label "a" \(labels: none\)'):
        evaluate(p.right, {}, {}, 4)


# --------------------------------------------------------------------------------------------
# Properties files
# --------------------------------------------------------------------------------------------

def test_read_properties(tmp_path):
    f = tmp_path / "m.props"
    f.write_text('// RESULT: 0.4\nPmaxmin=? [ F "target" ];\n\n'
                 '// two on one line, without semicolons\n'
                 'Pmaxmax=? [ F "target" ] Pminmin=? [ F<=3 "target" ]\n'
                 '"named": Pmin=? [ !"a"\n    U<=5 "b" ] ;\n'
                 '\tP=? [ s!=1 U s=3 ]  // trailing comment\n')
    props = read_properties(f)
    assert [p.text for p in props] == [
        'Pmaxmin=? [ F "target" ]', 'Pmaxmax=? [ F "target" ]', 'Pminmin=? [ F<=3 "target" ]',
        '"named": Pmin=? [ !"a"\n    U<=5 "b" ]', "P=? [ s!=1 U s=3 ]"]
    assert [(p.controller, p.nature, p.bound) for p in props] == [
        ("max", "min", None), ("max", "max", None), ("min", "min", 3), ("min", "max", 5),
        ("max", "min", None)]
    assert props[3].name == "named" and props[3].left == Not(a)
    # Labels point into their own property's text (evaluate's errors).
    with pytest.raises(PropertyError) as err:
        evaluate(props[3].right, {}, {}, 1)
    assert str(err.value) == ("property '\"named\": Pmin=? [ !\"a\"     U<=5 \"b\" ]': unknown "
                              "label \"b\" (labels: none) at position 33")


@pytest.mark.parametrize("content, line, message", [
    ('Pmax=? [ F "a" ]\nconst int k=100;\nPmax=? [ F<=k "a" ]\n', 2,
     "property 'const int k=100;': constants ('const') are not supported: write the value "
     "into the property at position 1"),
    ('// C1\nP>=1 [ F "finished" ]\n', 2,
     "property 'P>=1 [ F \"finished\" ]': only queries P...=? are supported, not a probability "
     "bound (P>=...) at position 2"),
    ('Pmax=? [ F "a" ]\n\nPmax=? [ F\n  X "a" ]\n', 4,
     "property 'Pmax=? [ F   X \"a\" ]': nested temporal operators are not supported (X "
     "inside another) at position 14"),
    ('label "g" = s=2;\n', 1, "property 'label \"g\" = s=2;': label definitions ('label') are "
     "not supported: use the model's labels at position 1"),
    ('Pmax=? [ F<=1000000000000 "a" ]\n', 1, "property 'Pmax=? [ F<=1000000000000 \"a\" ]': "
     "step bound 1000000000000 is too large (at most 100000000) at position 13"),
    ("// only comments\n\n", 1, "property '': no property in the file at position 1"),
])
def test_read_properties_errors_name_file_and_line(tmp_path, content, line, message):
    f = tmp_path / "m.props"
    f.write_text(content)
    with pytest.raises(PropertyError) as err:
        read_properties(f)
    assert str(err.value) == f"{f}:{line}: {message}"


def test_read_properties_missing_file(tmp_path):
    with pytest.raises(InputError, match="properties file not found"):
        read_properties(tmp_path / "none.props")


# --------------------------------------------------------------------------------------------
# Round trips: format -> parse gives the same property
# --------------------------------------------------------------------------------------------

NAMES = st.sampled_from(["a", "goal", "init", "x_1", "with space"])
VARIABLES = st.sampled_from(["s", "x", "counter"])
INTS = st.integers(-5, 10 ** 6)
OPS = st.sampled_from(["=", "!=", "<", "<=", ">", ">="])


COMPARES = st.one_of(st.builds(Compare, VARIABLES, OPS, INTS),
                    st.builds(Compare, INTS, OPS, VARIABLES),
                    st.builds(Compare, VARIABLES, OPS, VARIABLES))
ATOMS = st.one_of(st.builds(Const, st.booleans()), st.builds(Label, NAMES),
                  st.builds(Var, VARIABLES), COMPARES)
FORMULAS = st.recursive(ATOMS, lambda sub: st.one_of(
    st.builds(Not, sub),
    st.builds(And, st.lists(sub, min_size=2, max_size=4).map(tuple)),
    st.builds(Or, st.lists(sub, min_size=2, max_size=4).map(tuple)),
    st.builds(Implies, sub, sub),
    st.builds(Iff, sub, sub)), max_leaves=25)


@settings(max_examples=300, deadline=None)
@given(FORMULAS, FORMULAS, st.sampled_from(["F", "U", "G"]),
       st.one_of(st.none(), st.integers(0, MAX_BOUND)),
       st.sampled_from(["max", "min"]), st.sampled_from(["max", "min"]))
def test_format_parse_round_trip(left, right, path, bound, controller, nature):
    kind = "globally" if path == "G" else "until"
    p = Property("", controller, nature, kind, T if path == "F" else left,
                 None if path == "G" else right, bound)
    text = format_property(p)
    q = parse_property(text)
    assert (q.controller, q.nature, q.kind, q.left, q.right, q.bound) == (
        p.controller, p.nature, p.kind, p.left, p.right, p.bound), text
    assert format_property(q) == text
    assert parse_property(f"Pmax=? [ F {format_formula(right)} ]").right == right


@settings(max_examples=100, deadline=None)
@given(FORMULAS, st.integers(0, 2 ** 6 - 1))
def test_evaluate_agrees_with_python(formula, bits):
    labels = {n: np.array([(bits >> (i + k)) & 1 for i in range(4)], bool)
              for k, n in enumerate(["a", "goal", "init", "x_1", "with space"])}
    variables = {"s": np.array([0, 1, 0, 1]), "x": np.array([2, -5, 0, 10 ** 6]),
                 "counter": np.array([1, 1, 0, 0])}

    def py(f, i):
        if isinstance(f, Const):
            return f.value
        if isinstance(f, Label):
            return bool(labels[f.name][i])
        if isinstance(f, Var):
            return None if variables[f.name][i] not in (0, 1) else bool(variables[f.name][i])
        if isinstance(f, Compare):
            lv = variables[f.left][i] if isinstance(f.left, str) else f.left
            rv = variables[f.right][i] if isinstance(f.right, str) else f.right
            return {"=": lv == rv, "!=": lv != rv, "<": lv < rv, "<=": lv <= rv, ">": lv > rv,
                    ">=": lv >= rv}[f.op]
        if isinstance(f, Not):
            return not py(f.arg, i)
        if isinstance(f, And):
            return all([py(x, i) for x in f.args])
        if isinstance(f, Or):
            return any([py(x, i) for x in f.args])
        if isinstance(f, Implies):
            return (not py(f.left, i)) or py(f.right, i)
        return py(f.left, i) == py(f.right, i)

    def uses_nonboolean_var(f):
        if isinstance(f, Var):
            return np.any((variables[f.name] != 0) & (variables[f.name] != 1))
        kids = (f.args if isinstance(f, (And, Or)) else (f.arg,) if isinstance(f, Not) else
                (f.left, f.right) if isinstance(f, (Implies, Iff)) else ())
        return any(uses_nonboolean_var(k) for k in kids)

    if uses_nonboolean_var(formula):
        with pytest.raises(PropertyError, match="is not boolean"):
            evaluate(formula, labels, variables, 4)
        return
    got = evaluate(formula, labels, variables, 4)
    assert got.tolist() == [py(formula, i) for i in range(4)]


def test_properties_file_size_is_capped(tmp_path):
    from mtimdp_cli.spec.pctl import MAX_FILE

    f = tmp_path / "big.props"
    f.write_text('Pmax=? [ F "a" ];\n' * (MAX_FILE // 18 + 1))
    t0 = time.perf_counter()
    with pytest.raises(PropertyError) as err:
        read_properties(f)
    assert time.perf_counter() - t0 < 1.0
    assert "properties file longer than 1000000 characters at position 1000001" in str(err.value)


PROPS = ['Pmaxmin=? [ !"unsafe" U<=10 "goal" ]', 'P=? [ s!=1 U s=3 ]', 'Pmax=? [ G<=4 x<2 ]',
         '"n": Pminmax=? [ F ("a" | !b) & x>=-3 => y=2 ]']


PIECES = [*'PFGUX!&|()[]=?<>"a 0123456789-:;{}/', "", "<=", "=>"]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(PROPS), st.lists(st.tuples(st.integers(0, 60), st.sampled_from(PIECES)),
                                        max_size=4))
def test_damaged_properties_give_a_property_or_one_error(text, edits):
    for at, piece in edits:
        text = text[:at] + piece + text[at + 1:]
    try:
        p = parse_property(text)
    except PropertyError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("property '")
    else:
        assert parse_property(format_property(p)).right == p.right
