"""The model type: invariants checked once in the constructor, exact .npz round trip,
deterministic files."""

from __future__ import annotations

import numpy as np
import pytest

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import ModelError
from mtimdp_cli.imdp import IMDP, from_entries

from .conftest import CONFIGS


def tiny(**change):
    base = dict(n_states=3, choice_state=[0, 0], choice_action=[0, 1],
                entry_choice=[0, 0, 1], entry_col=[1, 2, 2], entry_lo=[0.3, 0.4, 1.0],
                entry_hi=[0.6, 0.7, 1.0], goal=[False, False, True], avoid=[False, True, False])
    base.update(change)
    return from_entries(**{k: np.asarray(v) for k, v in base.items()})


def test_valid_model_sizes():
    m = tiny()
    assert (m.n_states, m.n_choices, m.n_rows, m.n_transitions) == (3, 2, 2, 3)
    assert m.choice_state.tolist() == [0, 0]


@pytest.mark.parametrize("change,message", [
    (dict(entry_lo=[-0.1, 0.4, 1.0]), "not an interval inside"),
    (dict(entry_hi=[0.6, 1.2, 1.0]), "not an interval inside"),
    (dict(entry_lo=[0.7, 0.4, 1.0]), "not an interval inside"),
    (dict(entry_lo=[0.6, 0.5, 1.0]), "sum of lower bounds 1.1"),
    (dict(entry_hi=[0.3, 0.6, 1.0], entry_lo=[0.1, 0.2, 1.0]), "sum of upper bounds 0.9"),
    (dict(entry_col=[2, 1, 2]), "strictly increasing"),
    (dict(entry_col=[1, 3, 2]), "outside 0..n_states-1"),
    (dict(choice_action=[1, 1]), "action labels must be strictly increasing"),
])
def test_invariants_are_enforced(change, message):
    with pytest.raises(ModelError, match=message):
        tiny(**change)


def test_npz_round_trip_is_exact_and_bytes_are_deterministic(tmp_path):
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(15, 15))
    m = build_abstraction(cfg, "mtp").imdp
    assert m.has_subregions
    m.save(tmp_path / "a.npz")
    back = IMDP.load(tmp_path / "a.npz")
    assert back.same_as(m)
    back.save(tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    # a second build from the same config and seed gives the same bytes
    build_abstraction(cfg, "mtp").imdp.save(tmp_path / "c.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "c.npz").read_bytes()
    # stored, not compressed (speed); files of earlier versions (zlib members) still load
    import zipfile

    with zipfile.ZipFile(tmp_path / "a.npz") as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    np.savez_compressed(tmp_path / "z.npz", **dict(np.load(tmp_path / "a.npz")))
    assert IMDP.load(tmp_path / "z.npz").same_as(m)


def test_wrong_format_version_is_refused(tmp_path):
    m = tiny()
    m.save(tmp_path / "m.npz")
    data = dict(np.load(tmp_path / "m.npz"))
    data["format_version"] = np.array(99)
    np.savez(tmp_path / "old.npz", **data)
    with pytest.raises(ModelError, match="format version 99"):
        IMDP.load(tmp_path / "old.npz")


def test_sub_region_rows_must_lie_inside_the_choice_row():
    # row 1 = sub-region A over {1, 2}; row 2 = sub-region B, all mass on 1;
    # row 0 = their hull: successor 2 is missing from B, so its hull lower bound must be 0.
    def model(hull_lo, hull_hi, **change):
        args = dict(state_ptr=[0, 1, 1, 1], choice_action=[0], choice_row=[0],
                    row_ptr=[0, 2, 4, 5], cols=[1, 2, 1, 2, 1],
                    lo=hull_lo + [0.3, 0.4, 1.0], hi=hull_hi + [0.6, 0.7, 1.0],
                    goal=[False, False, True], avoid=[False, True, False],
                    sub_ptr=[0, 2], sub_rows=[1, 2])
        args.update(change)
        return IMDP(**args)

    assert model([0.3, 0.0], [1.0, 0.7]).has_subregions
    with pytest.raises(ModelError, match="row 0 does not contain its sub-region row 1"):
        model([0.35, 0.0], [1.0, 0.7])  # lower bound above sub-region A's
    with pytest.raises(ModelError, match="row 0 does not contain its sub-region row 2"):
        model([0.3, 0.0], [0.9, 0.7])  # upper bound below sub-region B's 1.0
    with pytest.raises(ModelError, match="row 0 does not contain its sub-region row 2"):
        model([0.3, 0.2], [1.0, 0.7])  # positive lower bound where B puts no mass
    with pytest.raises(ModelError, match="sub_ptr and sub_rows go together"):
        model([0.3, 0.0], [1.0, 0.7], sub_rows=None)


def test_arrays_are_read_only():
    m = tiny()
    with pytest.raises(ValueError):
        m.lo[0] = 0.5


def test_hull_check_in_small_chunks_finds_the_same(monkeypatch):
    import mtimdp_cli.imdp as imdp_module

    cfg = load_config(CONFIGS / "example1.yaml")
    m = build_abstraction(cfg).imdp
    monkeypatch.setattr(imdp_module, "CHECK_CHUNK", 300)
    IMDP(**{k: getattr(m, k) for k in ("state_ptr", "choice_action", "choice_row", "row_ptr",
                                       "cols", "lo", "hi", "goal", "avoid", "sub_ptr",
                                       "sub_rows")})
    bad_lo = m.lo.copy()
    r = m.choice_row[0]  # a hull row: raise one lower bound above the smaller sub-region's
    seg = np.arange(m.row_ptr[r], m.row_ptr[r + 1])
    e = seg[np.argmax(m.hi[seg] - m.lo[seg])]
    bad_lo[e] = (m.lo[e] + m.hi[e]) / 2
    with pytest.raises(ModelError, match="does not contain its sub-region row"):
        IMDP(**{**{k: getattr(m, k) for k in ("state_ptr", "choice_action", "choice_row",
                                             "row_ptr", "cols", "hi", "goal", "avoid",
                                             "sub_ptr", "sub_rows")}, "lo": bad_lo})
