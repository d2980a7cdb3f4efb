"""The grid of a sweep: ``--set KEY=VALUES`` axes, their Cartesian product and the folder name
of each point.

``--set partition.cells=[18,20,22] --set noise.seed=0..9`` is the Cartesian product of its axes
(the first ``--set`` varies slowest), of at most :data:`MAX_POINTS` points, refused before any
point is made.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from .config import OVERRIDE_SOURCE, YamlLimitError, load_yaml, override_field
from .errors import ConfigError, Text

_RANGE = re.compile(r"(-?\d+)\.\.(-?\d+)(?::(\d+))?")


class SweepError(ConfigError):
    """A bad sweep option (``--set``, ``--plot``, ``--best``): one line, exit status 2."""


@dataclass(frozen=True)
class Axis:
    """One ``--set KEY=VALUES``: a config key and the values it takes, in order."""

    key: str
    values: tuple

    @property
    def short(self) -> str:
        """The key's last part (``cells`` for ``partition.cells``)."""
        return self.key.rsplit(".", 1)[-1]


def parse_set(text: str) -> Axis:
    """Parse ``KEY=VALUES``.

    VALUES is a YAML list ``[a, b, ...]`` (each entry one value; ``[[20, 20], [40, 40]]`` for
    per-axis lists), an integer range ``A..B`` or ``A..B:STEP`` (both ends included), or one
    YAML value. Numbers may be written ``2e4``. A number for a per-axis key stands for that
    number on every axis. Raises :class:`SweepError` naming ``--set`` and the key.
    """
    key, sep, values = text.partition("=")
    key, values = key.strip(), values.strip()
    if not sep or not key:
        raise SweepError(text, "KEY=VALUES, e.g. noise.seed=0..9 or partition.cells=[18,20,22]",
                         Text("no '='"), source=OVERRIDE_SOURCE)
    _, _, f = override_field(key)
    if not values:
        raise SweepError(key, "one value, a list [a, b, ...] or a range A..B", Text("nothing"),
                         source=OVERRIDE_SOURCE)
    if ".." in values and not values.startswith(("[", "{", "'", '"')):
        m = _RANGE.fullmatch(values)
        lo, hi, step = (int(m[1]), int(m[2]), int(m[3] or 1)) if m else (0, -1, 0)
        if not m or lo > hi or step < 1:
            raise SweepError(key, "a range A..B or A..B:STEP of integers, A <= B, STEP >= 1",
                             values, source=OVERRIDE_SOURCE)
        count = (hi - lo) // step + 1
        if count > MAX_POINTS:  # refused before a value is made
            raise SweepError(key, f"a range of at most {MAX_POINTS} values", Text(
                f"{values} ({_count(count)} values)"), source=OVERRIDE_SOURCE)
        return Axis(key, tuple(range(lo, hi + 1, step)))
    try:
        parsed = load_yaml(values)
    except yaml.YAMLError:
        raise SweepError(key, "a YAML value or list [a, b, ...]", values,
                         source=OVERRIDE_SOURCE) from None
    except YamlLimitError as exc:
        raise SweepError(key, f"a YAML value or list [a, b, ...] ({exc.allowed})",
                         Text(exc.got), source=OVERRIDE_SOURCE) from None
    if f.kind not in ("str", "token", "choice"):
        parsed = _numbers(parsed)
    if isinstance(parsed, list):
        if not parsed:
            raise SweepError(key, "at least one value", values, source=OVERRIDE_SOURCE)
        return Axis(key, tuple(parsed))
    return Axis(key, (parsed,))


def parse_sets(texts: Sequence[str]) -> list[Axis]:
    """:func:`parse_set` for every ``--set``; a key may appear once, and the grid has at most
    :data:`MAX_POINTS` points."""
    axes = [parse_set(t) for t in texts]
    seen: set[str] = set()
    for a in axes:
        if a.key in seen:
            raise SweepError(a.key, "each key in one --set (list all its values there)",
                             Text("given twice"), source=OVERRIDE_SOURCE)
        seen.add(a.key)
    check_points(axes)
    return axes


#: Most grid points of a sweep (each is validated before anything runs, then built and solved).
MAX_POINTS = 1000


def check_points(axes: Sequence[Axis]) -> None:
    """Refuse, before any point is made, a grid of more than :data:`MAX_POINTS` points."""
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_POINTS:
        raise SweepError("--set", f"a grid of at most {MAX_POINTS} points", Text(
            f"{_count(count)} points = " + " x ".join(str(len(a.values)) for a in axes)),
            source="sweep")


def _count(n: int) -> str:
    return str(n) if n < 10**9 else f"{n:.3g}"


def _numbers(x: Any) -> Any:
    # YAML 1.1 reads 2e4 (no dot) as a string; on a number-valued key it means the number.
    if isinstance(x, list):
        return [_numbers(v) for v in x]
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            return x
    return x


def grid_points(axes: Sequence[Axis]) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the axes' values as ``((key, value), ...)``; first axis slowest."""
    return [tuple(zip((a.key for a in axes), combo))
            for combo in itertools.product(*(a.values for a in axes))]


def point_label(point: Sequence[tuple[str, Any]], axes: Sequence[Axis]) -> str:
    """The folder name of a grid point, from its overrides: ``cells=18_count=20000_seed=0``.

    A key is shortened to its last part unless two swept keys share it (``seed`` and
    ``noise.seed``).
    """
    if not point:
        return "base"
    shorts = [a.short for a in axes]
    names = {a.key: a.short if shorts.count(a.short) == 1 else a.key for a in axes}
    text = "_".join(f"{names[k]}={_value_text(v)}" for k, v in point)
    return re.sub(r"[^A-Za-z0-9._=,+-]+", "_", text).lstrip(".") or "run"


def _value_text(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{int(v)}" if v.is_integer() and abs(v) < 1e15 else f"{v:g}"
    if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
        return "x".join(_value_text(x) for x in v)
    if isinstance(v, list) and v and all(
            isinstance(row, list) and all(isinstance(x, (int, float)) for x in row) for row in v):
        return ",".join(_value_text(x) for row in v for x in row)  # a matrix, row by row
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)
