"""The values other projects document for the models of ../shared/peer_models (SOURCES.txt there),
as data: an independent reference for ``mtimdp solve MODEL --property TEXT``.

Each row: the model's path relative to the peer_models folder, the property as PRISM / Storm
would write it with both directions spelled out (controller first, nature second; the models
with one choice per state keep SOURCES.txt's ``P=?``, and the point-interval MDP its ``Pmax=?``),
the documented value at the model's initial state, and the tolerance to compare with.

Nothing here reads the models: ``tests/test_foreign_read.py`` checks the table against the
readers and :mod:`tests.brute_force`.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import NamedTuple

#: Where the corpus lies: ../shared/peer_models beside the repository (absent: tests skip).
PEER_MODELS = Path(__file__).resolve().parents[2] / "shared" / "peer_models"

#: Directions of the four robust / cooperative values, in SOURCES.txt's order.
STORM_ORDER = ("maxmin", "maxmax", "minmax", "minmin")


class PeerValue(NamedTuple):
    model: str  # relative to PEER_MODELS
    prop: str
    value: float
    tol: float


def _storm(model: str, path: str, values: tuple[float, float, float, float]) -> list[PeerValue]:
    """Storm's RobustMdpPrctlModelCheckerTest: maxmin / maxmax / minmax / minmin, 1e-4."""
    return [PeerValue(f"storm/{model}.drn", f"P{d}=? [ {path} ]", v, 1e-4)
            for d, v in zip(STORM_ORDER, values, strict=True)]


def _robot(folder: str, delta: float) -> list[PeerValue]:
    """PRISM's robot.prism.props: with p = 0.5 - delta, Pmaxmin = max(p, 0.1 + 0.1 p) (the
    robot goes south, or east then round), Pmaxmax = 0.5 + delta."""
    p = 0.5 - delta
    return [PeerValue(f"{folder}/robot.tra", 'Pmaxmin=? [ F "goal1" ]', max(p, 0.1 + 0.1 * p),
                      1e-6),
            PeerValue(f"{folder}/robot.tra", 'Pmaxmax=? [ F "goal1" ]', 0.5 + delta, 1e-6)]


_COIN = "prism_coin2_int/coin2_int.tra"
#: coin2_int.prism.props prints 6 digits for its unbounded values, computed by PRISM's value
#: iteration (stopped at a relative change of 1e-6): the exact Pmaxmax value is 0.3249961...,
#: 1.1e-6 from the printed 0.324995. So those rows get 1e-5; the bounded ones (16 digits) 1e-6.
_COIN_UNBOUNDED_TOL = 1e-5

_DTMC = "prism_idtmc_export/dtmc_pctl.tra"
#: dtmc_pctl.prism.props: exact fractions (all intervals are points: every direction agrees).
_DTMC_VALUES = [
    ("F<=0 s=2", Fraction(0)), ("F<=2 s=2", Fraction(1, 8)), ("F<=3 s=2", Fraction(1, 8)),
    ("F<=10 s=2", Fraction("0.16650390625")), ("F s=2", Fraction(1, 6)),
    ("F s=2|s=4", Fraction(1, 3)), ("s!=1 U<=1 s=3", Fraction(1, 2)),
    ("s!=1 U<=8 s=3", Fraction(1, 2)), ("s!=1 U s=3", Fraction(1, 2)),
]


def _dtmc() -> list[PeerValue]:
    rows = []
    for path, value in _DTMC_VALUES:
        # Bounded values are finite sums of dyadic products: exact in floats. Unbounded ones
        # are limits, reached by iteration only up to its stopping tolerance.
        tol = 1e-12 if "<=" in path else 1e-9
        for op in ("P", "Pmin", "Pmax"):
            rows.append(PeerValue(_DTMC, f"{op}=? [ {path} ]", float(value), tol))
    return rows


PEER_VALUES: list[PeerValue] = [
    *_storm("tiny-01", 'F "target"', (0.4, 0.5, 0.5, 0.4)),
    *_storm("tiny-03", 'F "target"', (0.4, 0.6, 0.5, 0.3)),
    *_storm("tiny-03", 'F<=3 "target"', (0.4, 0.6, 0.5, 0.3)),
    *_storm("tiny-04", 'F "target"', (1.0, 1.0, 0.42857, 0.42)),
    *_storm("tiny-05", 'F "target"', (0.3, 0.4, 0.4, 0.3)),  # the initial state is state 2
    *_robot("prism_robot_export", 0.01),
    *_robot("prism_robot_d0.25", 0.25),
    PeerValue(_COIN, 'Pmaxmin=? [ F<=100 "finished" ]', 0.9041842818260193, 1e-6),
    PeerValue(_COIN, 'Pmaxmax=? [ F<=100 "finished" ]', 0.9852687856874977, 1e-6),
    PeerValue(_COIN, 'Pminmax=? [ F<=100 "finished" ]', 0.7649865690618753, 1e-6),
    PeerValue(_COIN, 'Pminmin=? [ F<=100 "finished" ]', 0.44490355232820333, 1e-6),
    PeerValue(_COIN, 'Pmaxmin=? [ F "finished"&!"agree" ]', 0.101786, _COIN_UNBOUNDED_TOL),
    PeerValue(_COIN, 'Pmaxmax=? [ F "finished"&!"agree" ]', 0.324995, _COIN_UNBOUNDED_TOL),
    PeerValue(_COIN, 'Pminmin=? [ F "finished"&"all_coins_equal_0" ]', 0.114195,
              _COIN_UNBOUNDED_TOL),
    # Not documented by PRISM's tests; SOURCES.txt: Storm and PRISM both give 0.3 (0 -> 1 with
    # 0.6, then 1 -> 2, a deadlock, with 0.5). Points only: every direction agrees.
    PeerValue("prism_mdp_deadlocks/mdp-deadlocks.tra", 'Pmax=? [ F<=2 "deadlock" ]', 0.3, 1e-12),
    *_dtmc(),
]
