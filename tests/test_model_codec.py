"""The compact encoding of ``abstraction.npz`` (mtimdp_cli/model_codec.py): exact round trip
(bit patterns, -0.0 included), the same bytes compiled or not, a hand-worked example, the
fallbacks, refusal of inconsistent files, and version-1 files still loading."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli import imdp_check, model_codec
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import ModelError
from mtimdp_cli.imdp import IMDP, read_npz, save_npz
from tests.conftest import CONFIGS

NUMBA = pytest.importorskip("numba") is not None


def entries(seed: int, rows: int, max_len: int, max_step: int, values: int):
    """Random rows of strictly increasing successors and bounds drawn from a few values."""
    rng = np.random.default_rng(seed)
    lens = rng.integers(0, max_len + 1, rows)
    row_ptr = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    steps = rng.integers(1, max_step + 1, int(row_ptr[-1]))
    starts = rng.integers(0, 50, rows)
    cols = np.concatenate([s + np.cumsum(steps[a:b]) for s, a, b in
                           zip(starts, row_ptr[:-1], row_ptr[1:])] + [np.zeros(0, np.int64)])
    table = np.concatenate([[0.0, -0.0, 1.0, 5e-324], rng.random(values)])
    lo = table[rng.integers(0, len(table), len(cols))]
    hi = table[rng.integers(0, len(table), len(cols))]
    return {"row_ptr": row_ptr, "cols": cols.astype(np.int64), "lo": lo, "hi": hi}


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def coded(arrays, compiled: bool, monkeypatch) -> dict:
    monkeypatch.setattr(imdp_check, "MIN_ENTRIES", 0 if compiled else 1 << 62)
    return model_codec.encode(arrays)


def test_hand_worked_example():
    arrays = {"row_ptr": np.array([0, 3, 3, 5]), "cols": np.array([2, 3, 7, 0, 300]),
              "lo": np.array([0.5, 0.25, 0.5, 0.0, 0.25]),
              "hi": np.array([0.75, 0.5, 0.75, 1.0, 0.5])}
    e = model_codec.encode(arrays)
    assert "cols" not in e and "lo" not in e and "hi" not in e
    np.testing.assert_array_equal(e["cols_first"], [2, 0, 0])  # the empty row keeps 0
    assert e["cols_step"].dtype == np.uint16  # 300 does not fit a byte
    np.testing.assert_array_equal(e["cols_step"], [0, 1, 4, 0, 300])
    # the three pairs, sorted by (lo, hi): (0, 1), (0.25, 0.5), (0.5, 0.75)
    np.testing.assert_array_equal(e["bound_lo"], [0.0, 0.25, 0.5])
    np.testing.assert_array_equal(e["bound_hi"], [1.0, 0.5, 0.75])
    assert e["bound_code"].dtype == np.uint8
    np.testing.assert_array_equal(e["bound_code"], [2, 1, 2, 0, 1])
    back = model_codec.decode(e, "m.npz")
    for name in ("cols", "lo", "hi"):
        np.testing.assert_array_equal(back[name], arrays[name])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rows=st.integers(0, 40), max_len=st.integers(0, 30),
       max_step=st.sampled_from([1, 255, 256, 70_000, 2**33]), values=st.integers(0, 400))
def test_round_trip_is_exact_and_the_same_compiled_or_not(seed, rows, max_len, max_step,
                                                          values):
    arrays = entries(seed, rows, max_len, max_step, values)
    with pytest.MonkeyPatch.context() as mp:
        plain = coded(arrays, False, mp)
        fast = coded(arrays, True, mp) if NUMBA else plain
        assert plain.keys() == fast.keys()
        for name in plain:
            assert same_bits(plain[name], fast[name]), name
        for compiled in (False, True):
            mp.setattr(imdp_check, "MIN_ENTRIES", 0 if compiled else 1 << 62)
            back = model_codec.decode(plain, "m.npz")
            for name in ("row_ptr", "cols", "lo", "hi"):
                assert same_bits(back[name], arrays[name]), name
    within = np.ones(len(arrays["cols"]), bool)  # entries that are not a row's first
    within[arrays["row_ptr"][:-1][np.diff(arrays["row_ptr"]) > 0]] = False
    top = int(np.diff(arrays["cols"], prepend=0)[within].max(initial=0))
    assert plain["cols_step"].dtype == model_codec._unsigned(top)


def test_too_many_pairs_keep_the_raw_bounds(monkeypatch):
    arrays = entries(3, 30, 20, 3, 400)
    n_pairs = len(set(zip(arrays["lo"].view(np.uint64), arrays["hi"].view(np.uint64))))
    for compiled in (False, True) if NUMBA else (False,):
        monkeypatch.setattr(model_codec, "MAX_PAIRS", n_pairs - 1)
        e = coded(arrays, compiled, monkeypatch)
        assert "bound_code" not in e and same_bits(e["lo"], arrays["lo"])
        monkeypatch.setattr(model_codec, "MAX_PAIRS", n_pairs)
        e = coded(arrays, compiled, monkeypatch)
        assert len(e["bound_lo"]) == n_pairs and e["bound_code"].dtype == np.uint16


def test_saved_models_round_trip_and_shrink(tmp_path):
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(30, 30))
    m = build_abstraction(cfg, "mtp").imdp
    m.save(tmp_path / "m.npz")
    with zipfile.ZipFile(tmp_path / "m.npz") as zf:
        names = {i.filename.removesuffix(".npy") for i in zf.infolist()}
    assert {"cols_step", "bound_code"} <= names and not {"cols", "lo", "hi"} & names
    assert IMDP.load(tmp_path / "m.npz").same_as(m)
    raw = {name: getattr(m, name) for name in ("state_ptr", "choice_action", "choice_row",
                                               "row_ptr", "cols", "lo", "hi", "goal", "avoid",
                                               "sub_ptr", "sub_rows")}
    save_npz(tmp_path / "v1.npz", dict(raw, format_version=np.array(1)))  # version 1 layout
    assert IMDP.load(tmp_path / "v1.npz").same_as(m)
    assert (tmp_path / "m.npz").stat().st_size < (tmp_path / "v1.npz").stat().st_size / 2.5


@pytest.mark.parametrize("change, message", [
    (lambda e: e.pop("cols_step"), "m.npz: cols_step is missing"),
    (lambda e: e.pop("bound_hi"), "m.npz: bound_hi is missing"),
    (lambda e: e.update(cols_first=e["cols_first"][:-1]),
     "m.npz: cols_first and cols_step do not match row_ptr"),
    (lambda e: e.update(cols_step=e["cols_step"].astype(np.int16)),
     "m.npz: cols_step must be unsigned and cols_first integer"),
    (lambda e: e.update(bound_code=e["bound_code"] + 3),
     "m.npz: bound_code names pair 5, the file has 3"),
    (lambda e: e.update(bound_lo=e["bound_lo"][:2]),
     "m.npz: bound_code must be unsigned and bound_lo, bound_hi float64 of one length"),
    (lambda e: e.update(bound_code=e["bound_code"].reshape(1, -1)),
     r"m.npz: bound_code has shape \(1, 5\), expected one axis"),
])
def test_inconsistent_members_are_refused(change, message):
    arrays = {"row_ptr": np.array([0, 3, 3, 5]), "cols": np.array([2, 3, 7, 0, 300]),
              "lo": np.array([0.5, 0.25, 0.5, 0.0, 0.25]),
              "hi": np.array([0.75, 0.5, 0.75, 1.0, 0.5])}
    e = model_codec.encode(arrays)
    change(e)
    with pytest.raises(ModelError, match=f"^{message}$"):
        model_codec.decode(e, "m.npz")


def test_crafted_files_are_refused_naming_the_file(tmp_path):
    m = build_abstraction(load_config(CONFIGS / "double_integrator.yaml").replace(
        cells=(15, 15)), "mtp").imdp
    assert len(m.cols) > 0
    m.save(tmp_path / "m.npz")
    data = read_npz(tmp_path / "m.npz")
    cases = [
        (lambda e: e.update(cols_step=(e["cols_step"] + 200).astype(np.uint16)),
         "a successor index lies outside 0..n_states-1"),
        (lambda e: e.update(bound_code=e["bound_code"][:-1]),
         rf"lo has shape \({len(m.lo) - 1},\), expected \({len(m.lo)},\)"),
        (lambda e: e.pop("goal"), "goal is missing"),
    ]
    for i, (change, message) in enumerate(cases):
        e = dict(data)
        change(e)
        save_npz(tmp_path / f"bad{i}.npz", e)
        with pytest.raises(ModelError, match=f"^{tmp_path / f'bad{i}.npz'}: {message}$"):
            IMDP.load(tmp_path / f"bad{i}.npz")
