"""The compiled IMDP invariants (mtimdp_cli.imdp_check) find exactly what the numpy checks find
(same first violation, same message) on random models, valid and damaged; the file checksum
is the same compiled or not, and a damaged abstraction.npz is refused."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import mtimdp_cli.imdp_check as imdp_check
from mtimdp_cli.errors import ModelError
from mtimdp_cli.imdp import CHECKSUM, IMDP, read_npz

from .test_prism import random_imdp

pytestmark = pytest.mark.skipif(not imdp_check.usable(1 << 62), reason="numba not installed")
FIELDS = ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols", "lo", "hi", "goal",
          "avoid", "sub_ptr", "sub_rows")


def construct(kwargs: dict, compiled: bool, monkeypatch) -> str:
    """"ok" or the ModelError message, with the compiled or the numpy checks."""
    with monkeypatch.context() as mp:
        mp.setattr(imdp_check, "MIN_ENTRIES", 0 if compiled else 1 << 62)
        try:
            IMDP(**kwargs)
            return "ok"
        except ModelError as exc:
            return str(exc)


DAMAGE = ["none", "col_range", "col_order", "nan", "negative", "above_one", "lo_above_hi",
          "infeasible_lo", "infeasible_hi", "hull_lo", "hull_hi", "hull_missing", "hull_extra"]


@pytest.mark.slow
@settings(max_examples=250, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(m=st.one_of(random_imdp(), random_imdp(subregions=True),
                   random_imdp(subregions=True, zeros=True)),
       damage=st.sampled_from(DAMAGE), where=st.integers(0, 10 ** 6))
def test_compiled_checks_report_what_numpy_reports(monkeypatch, m, damage, where):
    kw = {k: None if getattr(m, k) is None else getattr(m, k).copy() for k in FIELDS}
    T, e = len(kw["cols"]), where % len(kw["cols"])
    lens = np.diff(kw["row_ptr"])
    if damage == "col_range":
        kw["cols"][e] = m.n_states + where % 3
    elif damage == "col_order" and lens.max() > 1:
        r = int(np.flatnonzero(lens > 1)[where % int((lens > 1).sum())])
        a = kw["row_ptr"][r]
        kw["cols"][a], kw["cols"][a + 1] = kw["cols"][a + 1], kw["cols"][a]
    elif damage == "nan":
        kw["lo" if where % 2 else "hi"][e] = np.nan
    elif damage == "negative":
        kw["lo"][e] = -0.25
    elif damage == "above_one":
        kw["hi"][e] = 1.5
    elif damage == "lo_above_hi":
        kw["lo"][e] = kw["hi"][e] + 0.125 if kw["hi"][e] < 0.9 else kw["lo"][e]
        kw["hi"][e] = min(kw["hi"][e], kw["lo"][e] - 0.0625) if kw["lo"][e] > 0.1 else 0.0
    elif damage == "infeasible_lo":
        kw["lo"][e] = kw["hi"][e] = 1.0
    elif damage == "infeasible_hi":
        r = int(np.searchsorted(kw["row_ptr"], e, side="right") - 1)
        kw["hi"][kw["row_ptr"][r]:kw["row_ptr"][r + 1]] = 0.0
        kw["lo"][kw["row_ptr"][r]:kw["row_ptr"][r + 1]] = 0.0
    elif damage.startswith("hull") and m.sub_rows is not None:
        h = kw["choice_row"][where % m.n_choices]
        a, b = kw["row_ptr"][h], kw["row_ptr"][h + 1]
        j = a + where % (b - a)
        if damage == "hull_lo":
            kw["lo"][j] = kw["hi"][j]
        elif damage == "hull_hi":
            kw["hi"][j] = kw["lo"][j]
        elif damage == "hull_missing":  # the hull forgets a successor: shift it
            kw["cols"][j] = kw["cols"][j] if j + 1 < b else kw["cols"][j]
            kw["lo"][j] = 0.5 if b - a > 1 else kw["lo"][j]
        else:
            kw["lo"][a:b] = np.maximum(kw["lo"][a:b], 1e-3)
    got = construct(kw, True, monkeypatch)
    want = construct(kw, False, monkeypatch)
    event("ok" if want == "ok" else want.split(":")[0][:40])
    assert got == want
    assert T == len(kw["cols"])


def test_compiled_checks_catch_each_violation(monkeypatch):
    """Hand-made cases: a sub-region row with mass outside its hull is refused by both."""
    base = dict(state_ptr=[0, 1, 1, 1], choice_action=[0], choice_row=[0],
                row_ptr=[0, 2, 4, 5], cols=[1, 2, 1, 2, 1], lo=[0.3, 0.0, 0.3, 0.4, 1.0],
                hi=[1.0, 0.7, 0.6, 0.7, 1.0], goal=[False, False, True],
                avoid=[False, True, False], sub_ptr=[0, 2], sub_rows=[1, 2])
    kw = {k: np.asarray(v) for k, v in base.items()}
    assert construct(kw, True, monkeypatch) == "ok"
    for j, value, row in ((0, 0.35, 1), (1, 0.2, 2)):
        bad = dict(kw, lo=kw["lo"].copy())
        bad["lo"][j] = value
        msg = construct(bad, True, monkeypatch)
        assert msg.startswith(f"row 0 does not contain its sub-region row {row}")
        assert msg == construct(bad, False, monkeypatch)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 100, 70_000])
def test_checksum_same_compiled_or_not(n):
    rng = np.random.default_rng(n)
    for arr in (rng.random(n), rng.integers(0, 99, n), rng.random(n) < 0.5):
        a = imdp_check.checksum("x", arr)
        b = _numpy_checksum("x", arr)
        assert a == b
        if n:
            changed = arr.copy()
            changed[n // 2] = not changed[n // 2] if arr.dtype == bool else changed[n // 2] + 1
            assert imdp_check.checksum("x", changed) != a
    assert imdp_check.checksum("x", np.zeros(3)) != imdp_check.checksum("y", np.zeros(3))
    assert imdp_check.checksum("x", np.zeros(3)) != imdp_check.checksum("x", np.zeros(3, int))


def _numpy_checksum(name, arr):
    """The definition, in Python integers."""
    import zlib

    raw = np.ascontiguousarray(arr).tobytes()
    raw += b"\0" * ((-len(raw)) % 8)
    total = zlib.crc32(f"{name}|{arr.dtype.str}|{arr.shape}".encode())
    G = 0x9E3779B97F4A7C15
    for i in range(len(raw) // 8):
        w = int.from_bytes(raw[8 * i:8 * i + 8], "little")
        k = ((i + 1) * G) % 2 ** 64
        total = (total + (w ^ k) * (k | 1)) % 2 ** 64
    return total


def test_damaged_files_are_refused(tmp_path):
    m = IMDP(state_ptr=[0, 1, 1], choice_action=[0], choice_row=[0], row_ptr=[0, 2],
             cols=[0, 1], lo=[0.25, 0.5], hi=[0.5, 0.75], goal=[False, True],
             avoid=[False, False])
    m.save(tmp_path / "m.npz")
    assert IMDP.load(tmp_path / "m.npz").same_as(m)
    raw = bytearray((tmp_path / "m.npz").read_bytes())
    at = raw.find(np.array([0.25, 0.5]).tobytes())
    raw[at] ^= 1  # one bit of lo (the pair table of the encoded file)
    (tmp_path / "bad.npz").write_bytes(bytes(raw))
    with pytest.raises(ModelError, match="bound_lo is damaged"):
        IMDP.load(tmp_path / "bad.npz")
    # without the checksum member (files of earlier versions): the zip's CRC-32 catches it
    data = read_npz(tmp_path / "m.npz")
    with zipfile.ZipFile(tmp_path / "old.npz", "w") as zf:
        for name, arr in data.items():
            with zf.open(f"{name}.npy", "w") as fh:
                np.lib.format.write_array(fh, arr)
    assert CHECKSUM not in read_npz(tmp_path / "old.npz")
    assert IMDP.load(tmp_path / "old.npz").same_as(m)
    raw = bytearray((tmp_path / "old.npz").read_bytes())
    raw[raw.find(np.array([0.25, 0.5]).tobytes())] ^= 1
    (tmp_path / "old_bad.npz").write_bytes(bytes(raw))
    with pytest.raises(ModelError, match="bound_lo is damaged .CRC-32"):
        IMDP.load(tmp_path / "old_bad.npz")
