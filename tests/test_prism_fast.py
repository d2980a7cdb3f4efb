"""The compiled ``.tra`` fast path reads exactly what the numpy tokenizer reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import mtimdp_cli.solvers.prism_read as prism_read
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import InputError
from mtimdp_cli.solvers import prism_fast
from mtimdp_cli.solvers.prism_export import export_prism

from .test_prism import BAD_TRA, DYNABS_LAB, DYNABS_TRA, GOOD, write_model

pytestmark = pytest.mark.skipif(not prism_fast.usable(),
                                reason="numba is not installed")
DATA = Path(__file__).resolve().parent / "data"
CONFIGS = Path(__file__).resolve().parent.parent / "configs"
COLUMNS = ("src", "choice", "dst", "lo", "hi", "label", "label_names", "line", "n_states",
           "n_choices", "n_transitions", "header_line")


def both(raw: bytes, monkeypatch) -> tuple:
    """The columns read by the fast path and by the numpy tokenizer."""
    with monkeypatch.context() as mp:
        mp.setattr(prism_fast, "MIN_BYTES", 0)
        fast = prism_read._parse_tra(Path("m.tra"), raw)
    with monkeypatch.context() as mp:
        mp.setattr(prism_fast, "MIN_BYTES", 0)
        mp.setattr(prism_fast, "_parts", lambda size: 3)
        split = prism_read._parse_tra(Path("m.tra"), raw)
    assert_same(split, fast)
    with monkeypatch.context() as mp:
        mp.setattr(prism_fast, "MIN_BYTES", 1 << 62)
        slow = prism_read._parse_tra(Path("m.tra"), raw)
    return fast, slow


def assert_same(fast, slow) -> None:
    for name in COLUMNS:
        a, b = getattr(fast, name), getattr(slow, name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), name
            if a.dtype.kind == "f":  # bit for bit, signed zeros included
                assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), name
        else:
            assert a == b, name


def assert_same_in_pieces(raw: bytes, parts=(2, 3, 5)) -> dict | None:
    """Read in several pieces (threads), the columns are those of one piece, bit for bit."""
    buf = np.frombuffer(raw, np.uint8)
    whole = prism_fast.parse(buf, 1)
    for p in parts:
        split = prism_fast.parse(buf, p)
        assert (split is None) == (whole is None)
        if whole is not None:
            assert split.keys() == whole.keys()
            for key, value in whole.items():
                if isinstance(value, np.ndarray):
                    assert value.dtype == split[key].dtype, key
                    assert value.tobytes() == split[key].tobytes(), (p, key)
                else:
                    assert value == split[key], (p, key)
    return whole


def test_same_columns_on_the_suites_files(tmp_path, monkeypatch):
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(11, 11))
    ab = build_abstraction(cfg, "mtp")
    files = [export_prism(ab.imdp, tmp_path / model, "m", 3, model=model).tra
             for model in ("imdp", "rmdp")] + [DATA / "robot6.tra"]
    texts = [p.read_bytes() for p in files] + [GOOD.encode(), DYNABS_TRA.encode()]
    for raw in texts:
        fast, slow = both(raw, monkeypatch)
        assert_same(fast, slow)
        assert_same_in_pieces(raw)
    assert fast.lo.tolist() == [1.0, 1.0, 0.1, 0.6, 0.05, 0.2, 0.5, 0.5, 0.1]


def test_pieces_number_lines_and_labels_as_the_whole_file():
    """Labels first seen in a later piece keep the file's order of first appearance; a first
    piece of comments only (no header) and comment-only pieces fall back or pass through."""
    head = "".join(f"# comment {i}\n" for i in range(30)) + "3 2 8\n"
    body = ("0 0 0 [0.5,0.5] b\n0 0 1 0.5 b\n# mid\n\n1 0 1 1 c\n"
            + "# pad\n" * 20 + "2 0 0 0.25 a\n2 0 2 0.75 a\n2 1 2 1\n2 2 0 [0.1,0.2] b\n"
            "2 2 1 [0.8,0.9] b\n")
    for text in (head + body, "3 2 8\n" + body, head + body.replace("\n", "\r\n")):
        whole = assert_same_in_pieces(text.encode(), parts=(2, 3, 4, 7, 40))
        assert whole["label_names"] == [b"b", b"c", b"a", b""]
        assert whole["label"].tolist() == [0, 0, 1, 2, 2, 3, 0, 0]
        assert whole["src"].tolist() == [0, 0, 1, 2, 2, 2, 2, 2]
    lines = whole["line"].tolist()
    assert lines[:4] == [32, 33, 36, 57], lines  # 30 comments, the header, "# mid", a blank
    assert len(prism_fast._pieces(np.frombuffer(b"1 1 1\n0 0 0 1\n", np.uint8), 9)) == 2


@pytest.mark.parametrize("text, line, message", BAD_TRA)
def test_malformed_files_keep_their_message(tmp_path, monkeypatch, text, line, message):
    tra = write_model(tmp_path, text)
    monkeypatch.setattr(prism_fast, "MIN_BYTES", 0)
    monkeypatch.setattr(prism_fast, "_parts", lambda size: 3)
    with pytest.raises(InputError) as err:
        prism_read.read_prism(tra)
    assert str(err.value) == f"{tra}:{line}: {message}"


def test_whole_reader_gives_the_same_model(tmp_path, monkeypatch):
    tra = write_model(tmp_path, DYNABS_TRA, DYNABS_LAB)
    slow = prism_read.read_prism(tra, goal_label="reached", avoid_label="failed")
    monkeypatch.setattr(prism_fast, "MIN_BYTES", 0)
    fast = prism_read.read_prism(tra, goal_label="reached", avoid_label="failed")
    assert fast.imdp.same_as(slow.imdp) and fast.action_names == slow.action_names


def test_halfway_values_are_rounded_once(monkeypatch):
    # 2**53 + 1 is exact in 64 bits and halfway between two doubles: ties go to even (2**53);
    # 0.1 + 2**-56 style values have more than 19 digits and take the fallback too.
    nums = ["9007199254740993", "9007199254740995", "1e-400", "4.9e-324", "1e30",
            "0.30000000000000004", "0.1000000000000000055511151231257827", "5e-324", "0.0",
            "1.", ".5", "00.25", "1E-3", "2.5e+1"]
    body = "".join(f"0 0 {i} {v} a\n" for i, v in enumerate(nums))
    raw = f"# Transitions (IMDP)\n1 1 {len(nums)}\n{body}".encode()
    fast, slow = both(raw, monkeypatch)
    assert_same(fast, slow)
    assert fast.lo.tolist() == [float(v) for v in nums]


@st.composite
def decimal_text(draw) -> str:
    """Decimal strings of every shape the scanner reads: up to 25 digits (some past 19, some
    leading or trailing zeros), an optional point, an optional exponent with sign."""
    int_part = draw(st.text("0123456789", max_size=12))
    frac = draw(st.one_of(st.none(), st.text("0123456789", max_size=25)))
    if not int_part and not frac:
        int_part = "0"
    text = int_part + ("" if frac is None else "." + frac)
    if draw(st.booleans()):
        text += draw(st.sampled_from("eE")) + draw(st.sampled_from(["", "+", "-"])) + str(
            draw(st.integers(0, 400)))
    return text


_number = st.one_of(
    st.floats(0, 1).map(repr),
    st.integers(0, 1).map(str),
    st.floats(0, 1).map(lambda x: f"{x:.{np.random.default_rng(0).integers(1, 20)}g}"),
    st.floats(1e-30, 1e-3).map(lambda x: f"{x:e}"),
    st.sampled_from(["1", "0", "1.0", "0.5", "1e-12", "0.333", "7E-5"]),
    decimal_text(),
)
_line = st.tuples(st.integers(0, 40), st.integers(0, 3), st.integers(0, 40), _number,
                  st.one_of(st.none(), _number), st.one_of(st.none(), st.sampled_from(
                      ["a", "a17", "east", "b_2", "x" * 30])))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(lines=st.lists(_line, max_size=40), comments=st.lists(st.integers(0, 45), max_size=4),
       crlf=st.booleans(), blank=st.booleans())
def test_random_files_read_the_same(monkeypatch, lines, comments, crlf, blank):
    """Random (not necessarily valid) files: both readers give the same columns, or the fast
    path gives up and the numpy tokenizer reads the file (the same columns, by construction)."""
    out = ["# Transitions (IMDP)", f"41 5 {len(lines)}"]
    for src, ch, dst, a, b, label in lines:
        prob = a if b is None else f"[{a},{b}]"
        out.append(f"{src} {ch} {dst} {prob}" + ("" if label is None else f" {label}"))
    for at in comments:
        out.insert(min(at, len(out) - 1) + 1, "# a comment" if not blank else "")
    end = "\r\n" if crlf else "\n"
    raw = (end.join(out) + end).encode()
    fast, slow = both(raw, monkeypatch)
    assert_same(fast, slow)
    direct = prism_fast.parse(np.frombuffer(raw, np.uint8))
    assert direct is not None and np.array_equal(direct["lo"], slow.lo)
    assert_same_in_pieces(raw)


def test_pow10_table_is_exact():
    """Every entry is floor(10**e * 2**s) with 2**127 <= it < 2**128 (Python integers)."""
    p_hi, p_lo, p_s = prism_fast.pow10_table()
    for k, e in enumerate(range(prism_fast.E_MIN, prism_fast.E_MAX + 1)):
        p = (int(p_hi[k]) << 64) | int(p_lo[k])
        s = int(p_s[k])
        num, den = (10 ** e, 1) if e >= 0 else (1, 10 ** -e)
        num, den = (num << s, den) if s >= 0 else (num, den << -s)
        assert p == num // den and 1 << 127 <= p < 1 << 128, e


def to_double(m: int, e: int) -> tuple[float, bool]:
    return prism_fast._kernels()["to_double"](np.uint64(m), e)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None)
@given(m=st.one_of(st.integers(1, 10 ** 19 - 1), st.integers(1, 2 ** 64 - 1).filter(
    lambda m: m < 10 ** 19), st.integers(2 ** 52, 2 ** 54)), e=st.integers(-360, 320))
def test_integer_conversion_matches_float(m, e):
    """m * 10**e: either exactly float()'s double (correctly rounded), or left to float()."""
    value, ok = to_double(m, e)
    if ok:
        assert value == float(f"{m}e{e}") and np.float64(value).tobytes() == np.float64(
            float(f"{m}e{e}")).tobytes()


def test_integer_conversion_hard_cases():
    """Halfway and near-halfway significands, both tiers, and the cases left to float()."""
    cases = []
    for e in (-25, -17, -5, 0, 5, 23, 40, -300, 300):
        for d in (2 ** 53 + 1, 2 ** 53 + 3, 2 ** 54 + 2, 2 ** 63 + 2 ** 10, 2 ** 64 - 1):
            m = d if d < 10 ** 19 else d // 10
            cases += [(m, e), (m - 1, e), (m + 1, e)]
    # Exactly halfway values written in decimal: 1 + 2**-53 (= 1.00000000000000011102230246...)
    # has 54 significant digits (left to float); 2**53 + 1 is 16 digits (integer path).
    cases += [(9007199254740993, 0), (4503599627370497, -1), (1, -400), (1, 400), (5, -324),
              (22250738585072014, -324), (17976931348623157, 292), (1, -22), (2 ** 53, 22)]
    left = 0
    for m, e in cases:
        value, ok = to_double(m, e)
        left += not ok
        if ok:
            assert value == float(f"{m}e{e}"), (m, e)
    assert left >= 4  # the halfway and out-of-range ones at least
    assert to_double(9007199254740993, 0) == (0.0, False)  # halfway: not decided here
    assert to_double(1, -400)[1] is False and to_double(5, -324)[1] is False


@settings(max_examples=400, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture])
@given(nums=st.lists(decimal_text(), min_size=1, max_size=30))
def test_scanner_reads_every_number_as_float_does(monkeypatch, nums):
    """Through the whole scanner (digits, exponent, > 19 digits, the float() fallback)."""
    body = "".join(f"0 0 {i} [{v},{v}] a\n0 1 {i} {v}\n" for i, v in enumerate(nums))
    raw = f"1 2 {2 * len(nums)}\n{body}".encode()
    fast = prism_fast.parse(np.frombuffer(raw, np.uint8))
    want = np.repeat([float(v) for v in nums], 2)
    assert fast is not None
    assert fast["lo"].tobytes() == want.tobytes() and fast["hi"].tobytes() == want.tobytes()
    assert fast["label_names"] == [b"a", b""] and fast["label"].tolist() == [0, 1] * len(nums)


def test_columns_come_out_at_their_size_without_copies():
    raw = b"# Transitions (IMDP)\n2 1 2\n0 0 0 [0.5,0.5] a\n0 0 1 0.5 a\n"
    fast = prism_fast.parse(np.frombuffer(raw, np.uint8))
    for name in ("src", "choice", "dst", "lo", "hi", "label", "line"):
        assert fast[name].flags.owndata and len(fast[name]) == 2, name
    assert fast["line"].tolist() == [3, 4] and fast["header"] == (2, 1, 2, 2)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lines=st.lists(st.tuples(st.integers(0, 6), st.integers(0, 2), st.integers(-1, 7),
                                st.sampled_from([(0.2, 0.5), (0.0, 1.0), (1.0, 1.0), (0.6, 0.4),
                                                 (-0.1, 0.2), (0.3, 1.5), (np.nan, 0.1)]),
                                st.sampled_from([0, 1, 2])), max_size=30))
def test_compiled_checks_match_numpy(lines):
    """The compiled pass finds the same first failing line of every check, the same choices and
    the same sums as the numpy checks, on valid and invalid columns alike."""
    lines = sorted(lines, key=lambda t: (t[0], t[1])) if len(lines) % 3 else lines
    cols = np.array([(s, c, d) for s, c, d, _, _ in lines], np.int64).reshape(-1, 3)
    bounds = np.array([b for *_, b, _ in lines], np.float64).reshape(-1, 2)
    d = prism_read._Tra(6, 0, len(lines), 1, cols[:, 0].copy(), cols[:, 1].copy(),
                        cols[:, 2].copy(), bounds[:, 0].copy(), bounds[:, 1].copy(),
                        np.array([lab for *_, lab in lines], np.int64), ["a", "b", ""],
                        np.arange(len(lines), dtype=np.int64) + 2)
    a = prism_fast.group_check(d, 6)
    b = prism_read._group_checks(d, 6)
    assert a[0].tolist() == b[0].tolist() and a[1] == b[1] and a[5] == b[5]
    assert np.array_equal(a[2], b[2])
    assert a[3].tobytes() == b[3].tobytes() and a[4].tobytes() == b[4].tobytes()


@settings(max_examples=100, deadline=None)
@given(rows=st.lists(st.lists(st.tuples(st.integers(0, 4), st.sampled_from([0.0, 0.25, 0.5])),
                              min_size=1, max_size=3), min_size=1, max_size=12))
def test_compiled_row_pooling_matches_numpy(rows):
    row_ptr = np.zeros(len(rows) + 1, np.int64)
    np.cumsum([len(r) for r in rows], out=row_ptr[1:])
    cols = np.array([c for r in rows for c, _ in r], np.int64)
    lo = np.array([v for r in rows for _, v in r])
    hi = lo + 0.5
    a = prism_read.pool_rows(row_ptr, cols, lo, hi, compiled=True)
    b = prism_read.pool_rows(row_ptr, cols, lo, hi)
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()
    distinct = {tuple(map(tuple, r)) for r in rows}
    assert len(a[1]) - 1 == len(distinct)


def test_integer_conversion_decides_nearly_everything():
    """The integer path must not quietly leave its work to float(): on 20000 random 17-digit
    probabilities it decides all but a handful, each exactly as float() reads it."""
    rng = np.random.default_rng(5)
    ms = rng.integers(10 ** 15, 10 ** 17, 20000)
    es = rng.integers(-20, -15, 20000)
    left = 0
    for m, e in zip(ms.tolist(), es.tolist(), strict=True):
        value, ok = to_double(m, e)
        left += not ok
        assert not ok or value == float(f"{m}e{e}")
    assert left <= 5


def read_both(tra: Path, monkeypatch, **kw):
    """read_prism's model or error message, by the compiled path and by numpy."""
    out = []
    for size in (0, 1 << 62):
        with monkeypatch.context() as mp:
            mp.setattr(prism_fast, "MIN_BYTES", size)
            try:
                out.append(prism_read.read_prism(tra, **kw))
            except InputError as exc:
                out.append(str(exc))
    return out


def assert_same_reading(fast, slow) -> None:
    """Both readers gave the same FILE:LINE message, or the same model, names and labels."""
    if isinstance(slow, str):
        assert fast == slow
    else:
        assert fast.imdp.same_as(slow.imdp) and fast.absorbing == slow.absorbing
        assert list(fast.action_names.items()) == list(slow.action_names.items())
        assert fast.labels.keys() == slow.labels.keys() and all(
            np.array_equal(fast.labels[k], slow.labels[k]) for k in fast.labels)


@settings(max_examples=120, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(lines=st.lists(st.tuples(st.integers(0, 4), st.integers(0, 2), st.integers(0, 5),
                                st.sampled_from(["[0.5,0.5]", "[0,1]", "1", "[0.2,0.9]",
                                                 "0.25", "[1,1]", "[0.7,0.1]"]),
                                st.sampled_from(["", " a", " b", " a17", " a3"])),
                      max_size=25),
       sort=st.booleans())
def test_whole_reader_same_model_or_message_on_random_files(tmp_path_factory, monkeypatch,
                                                            lines, sort):
    """Random small files (many invalid, some with unlabelled choices, repeated labels, sure
    self-loops): the compiled path gives the same model, action names and labels as numpy,
    or the same FILE:LINE message."""
    if sort:
        lines = sorted(set(lines), key=lambda t: (t[0], t[1], t[2]))
    n_choices = len({(s, c) for s, c, *_ in lines})
    body = "".join(f"{s} {c} {d} {p}{lab}\n" for s, c, d, p, lab in lines)
    tra = write_model(tmp_path_factory.mktemp("r"), f"6 {n_choices} {len(lines)}\n{body}",
                      '0="init" 1="goal" 2="unsafe"\n5: 1\n2: 0 2\n')
    fast, slow = read_both(tra, monkeypatch)
    event("error" if isinstance(slow, str) else "model")
    assert_same_reading(fast, slow)


_lab_line = st.one_of(
    st.tuples(st.integers(0, 7), st.lists(st.integers(0, 3), max_size=3)).map(
        lambda t: f"{t[0]}: " + " ".join(map(str, t[1]))),
    st.sampled_from(["", "  ", "x: 1", "3 1", "-1: 0", "2:0", "\t4:\t1 ", "# note", "9: 0"]))


@settings(max_examples=200, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture])
@given(body=st.lists(_lab_line, max_size=12))
def test_lab_fast_path_matches_line_by_line(tmp_path_factory, monkeypatch, body):
    lab = tmp_path_factory.mktemp("l") / "m.lab"
    lab.write_text("\n".join(['0="init" 1="goal" 2="unsafe"'] + body) + "\n")
    out = []
    for fast in (True, False):
        with monkeypatch.context() as mp:
            if not fast:
                mp.setattr(prism_read, "_lab_body_fast", lambda *a: False)
            try:
                out.append(prism_read._parse_lab(lab, 8))
            except InputError as exc:
                out.append(str(exc))
    a, b = out
    if isinstance(b, str):
        assert a == b
    else:
        assert a[1] == b[1] and a[0].keys() == b[0].keys()
        assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0])


@st.composite
def valid_tra(draw) -> tuple[str, int]:
    """A well-formed model: states 0..5, choices 0..k-1 in order, sorted distinct successors,
    feasible bounds; labels unlabelled, repeated within a state, ``a<int>`` or other."""
    out, n_choices = [], 0
    labels = draw(st.sampled_from([["a0", "a1", "a2"], ["a3", "a3", "a1"], ["", "x", "a1"],
                                   ["east", "west", "east"], ["", "", ""]]))
    for s in range(6):
        for c in range(draw(st.integers(0, 3))):
            n_choices += 1
            lab = labels[c]
            if draw(st.integers(0, 4)) == 0:  # a sure self-loop (absorbing if the only one)
                out.append(f"{s} {c} {s} 1{' ' + lab if lab else ''}")
                continue
            succ = sorted(draw(st.sets(st.integers(0, 5), min_size=1, max_size=4)))
            for d in succ:
                p = draw(st.sampled_from(["[0,1]", "[0.0,1.0]", "[0.1,1]", "[0,0.99]"]))
                out.append(f"{s} {c} {d} {p}{' ' + lab if lab else ''}")
    return "".join(x + "\n" for x in out), n_choices


@settings(max_examples=80, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(model=valid_tra())
def test_whole_reader_same_model_on_random_valid_files(tmp_path_factory, monkeypatch, model):
    body, n_choices = model
    n_lines = body.count("\n")
    tra = write_model(tmp_path_factory.mktemp("v"), f"# Transitions (IMDP)\n6 {n_choices} "
                      f"{n_lines}\n{body}", '# Labels\n0="init" 1="goal" 2="unsafe"\n5: 1\n')
    fast, slow = read_both(tra, monkeypatch)
    event("error" if isinstance(slow, str) else "model")
    assert_same_reading(fast, slow)
