"""The compiled ``.tra`` fast path reads exactly what the numpy tokenizer reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mtimdp_cli.solvers.prism_read as prism_read
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import InputError
from mtimdp_cli.solvers import prism_fast
from mtimdp_cli.solvers.prism_export import export_prism

from .test_prism import BAD_TRA, DYNABS_LAB, DYNABS_TRA, GOOD, write_model

pytestmark = pytest.mark.skipif(not prism_fast.usable(),
                                reason="no numba or no x87 extended precision")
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


def test_same_columns_on_the_suites_files(tmp_path, monkeypatch):
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(11, 11))
    ab = build_abstraction(cfg, "mtp")
    files = [export_prism(ab.imdp, tmp_path / model, "m", 3, model=model).tra
             for model in ("imdp", "rmdp")] + [DATA / "robot6.tra"]
    texts = [p.read_bytes() for p in files] + [GOOD.encode(), DYNABS_TRA.encode()]
    for raw in texts:
        fast, slow = both(raw, monkeypatch)
        assert_same(fast, slow)
    assert fast.lo.tolist() == [1.0, 1.0, 0.1, 0.6, 0.05, 0.2, 0.5, 0.5, 0.1]


@pytest.mark.parametrize("text, line, message", BAD_TRA)
def test_malformed_files_keep_their_message(tmp_path, monkeypatch, text, line, message):
    tra = write_model(tmp_path, text)
    monkeypatch.setattr(prism_fast, "MIN_BYTES", 0)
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


_number = st.one_of(
    st.floats(0, 1).map(repr),
    st.integers(0, 1).map(str),
    st.floats(0, 1).map(lambda x: f"{x:.{np.random.default_rng(0).integers(1, 20)}g}"),
    st.floats(1e-30, 1e-3).map(lambda x: f"{x:e}"),
    st.sampled_from(["1", "0", "1.0", "0.5", "1e-12", "0.333", "7E-5"]),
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
