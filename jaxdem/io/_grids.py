r"""Parameter grids from the command line and as outer products (SI values)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class Axis:
    """A grid axis given by its ends: `num` values from `start` to `stop`, log-spaced
    (`spacing="log"`, `numpy.geomspace`) or linearly (`"lin"`, `numpy.linspace`). Its values
    are made only when asked for (`numpy.asarray(axis)`), so that the size of a grid can be
    checked before any of it is held (`jaxdem sweep --v0-range 1:10:1000000000`)."""

    __slots__ = ("start", "stop", "num", "spacing")

    def __init__(self, start: float, stop: float, num: int, spacing: str = "log") -> None:
        self.start, self.stop, self.num, self.spacing = start, stop, int(num), spacing

    def __len__(self) -> int:
        return self.num

    @property
    def size(self) -> int:
        return self.num

    def values(self) -> np.ndarray:
        space = np.linspace if self.spacing == "lin" else np.geomspace
        return space(self.start, self.stop, self.num)

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        values = self.values()
        return values if dtype is None else values.astype(dtype)

    def __iter__(self):
        return iter(self.values())

    def __repr__(self) -> str:
        return f"Axis({self.start!r}, {self.stop!r}, {self.num}, {self.spacing!r})"


def parse_axis(text: str, number: Any = float) -> Axis | np.ndarray:
    """`parse_range`, with a range `A:B:N[:lin]` as an `Axis` (its values not yet made)."""
    text = text.strip()
    if not text:
        raise ValueError("empty range")
    if ":" not in text:
        return np.array([_number(x, text, number) for x in text.split(",")], dtype=float)
    parts = text.split(":")
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] not in ("log", "lin")):
        raise ValueError(f"range must be A:B:N, A:B:N:log or A:B:N:lin, got {text!r}")
    a, b = _number(parts[0], text, number), _number(parts[1], text, number)
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"the number of points in {text!r} must be an integer") from None
    if n < 1:
        raise ValueError(f"the number of points in {text!r} must be >= 1, got {n}")
    if len(parts) == 4 and parts[3] == "lin":
        return Axis(a, b, n, "lin")
    if a == 0 or b == 0 or (a > 0) != (b > 0):
        raise ValueError(
            f"a log-spaced range needs non-zero ends of one sign, got {text!r} "
            "(use A:B:N:lin for a linear one)"
        )
    return Axis(a, b, n, "log")


def parse_range(text: str, number: Any = float) -> np.ndarray:
    """A 1-D grid from a command-line spec (SI values; `number` reads each value, e.g. a
    quantity with a unit, `jaxdem.io._units.to_si`).

    - `"A:B:N"`: N values from A to B inclusive, **log-spaced** (A and B non-zero, same sign);
    - `"A:B:N:lin"`: N values, linearly spaced;
    - `"x1,x2,..."`: a list; `"x"`: one value.

    Raises `ValueError` with a one-line message for anything else. (`parse_axis` gives a range
    without making its values.)
    """
    return np.asarray(parse_axis(text, number))


def _number(x: str, text: str, number: Any = float) -> float:
    try:
        v = float(number(x))
    except ValueError as err:
        if number is float:
            raise ValueError(f"invalid number {x!r} in {text!r}") from None
        raise ValueError(f"{err} (in {text!r})") from None
    if not math.isfinite(v):
        raise ValueError(f"invalid number {x!r} in {text!r}")
    return v


def grid(**axes: Any) -> dict[str, np.ndarray]:
    """The outer product of 1-D axes as flat columns of equal length (first axis slowest).

    `grid(v0=[1, 2, 3], r_eff=[1e-7, 1e-6])` gives 6 rows. Scalars are axes of length 1.
    """
    names = list(axes)
    values = [np.atleast_1d(np.asarray(axes[n], dtype=float)) for n in names]
    for n, v in zip(names, values, strict=True):
        if v.ndim != 1:
            raise ValueError(f"grid axis {n} must be 1-D, got shape {v.shape}")
    mesh = np.meshgrid(*values, indexing="ij")
    return {n: m.reshape(-1) for n, m in zip(names, mesh, strict=True)}
