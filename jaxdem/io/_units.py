r"""Quantities with units, for the command line and material files: `"2 m/min"` → 0.0333 m/s.

Parsed with pint (the `[io]` extra, imported only when a value carries a unit); plain numbers
are SI and need no pint. A quantity of the wrong dimension is refused with a message naming
both units; so is a unit without a number (`"m"`, `"m/s"`: pint would read it as 1 of the unit)
and a number too large for a float. pint counts a radian as 1, so a frequency (`"10 Hz"`) would
pass for an angular velocity of 10 rad/s rather than 2π·10: a unit with an angle (`rad/s`) takes
only a quantity with an angle (`rad/s`, `deg/s`, `turn/s`, `rpm`) or a plain number.
"""

from __future__ import annotations

import functools
import math
import re

#: SI unit strings of `jaxdem.Params` (and v0) as pint reads them.
_PINT_UNIT = {"-": "dimensionless", "kg/m^3": "kg/m**3", "J/m^2": "J/m**2"}


@functools.cache
def _registry():
    try:
        import pint
    except ImportError:  # pragma: no cover - the [io] extra is missing
        raise ValueError(
            "a value with a unit needs pint: pip install 'jaxdem[io]' (or give the number in SI)"
        ) from None
    return pint.UnitRegistry()


#: A quantity's leading number (what pint reads as its magnitude): a decimal or an exponent form.
_LEADING_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _angle_power(quantity) -> float:
    """The power of the radian in `quantity`'s root units (0 for `Hz`, 1 for `rpm` or `rad/s`)."""
    return dict(quantity.to_root_units().units._units).get("radian", 0)


def to_si(text: str, unit: str) -> float:
    """The value of `text` in the SI `unit` (e.g. `to_si("0.3 um", "m") == 3e-7`). A plain
    number is returned as is (SI); anything else is parsed by pint and converted. Refused
    (`ValueError`): a unit without a number before it (`"m"`), and a value that is not finite
    (`"1e400"`, `"inf m"`)."""
    text = text.strip()
    try:
        value = float(text)
    except ValueError:
        pass
    else:
        if not math.isfinite(value):
            raise ValueError(f"{text!r} is not a finite number")
        return value
    if not _LEADING_NUMBER.match(text):
        raise ValueError(
            f"{text!r} has no number: give a value with its unit, e.g. '1 {unit}' "
            "(a bare unit is not read as 1)"
        )
    ureg = _registry()
    target = _PINT_UNIT.get(unit, unit)
    try:
        quantity = ureg.Quantity(text)
    except Exception:
        raise ValueError(f"cannot read {text!r} as a number or a quantity with a unit") from None
    if not isinstance(quantity, ureg.Quantity):  # a bare number in another form
        value = float(quantity)
        if not math.isfinite(value):
            raise ValueError(f"{text!r} is not a finite number")
        return value
    try:
        value = float(quantity.to(target).magnitude)
    except Exception:
        raise ValueError(
            f"{text!r} has the wrong dimension: expected {unit} "
            f"(got {quantity.units:~} = {quantity.dimensionality})"
        ) from None
    wanted, given = _angle_power(ureg.Quantity(1, target)), _angle_power(quantity)
    if wanted and not given:
        raise ValueError(
            f"{text!r} has no angle unit: {unit} takes one (rad/s, deg/s, turn/s, rpm) or a plain "
            f"number in {unit}; pint counts a radian as 1, so it would read a frequency f in Hz "
            "as f rad/s, where the angular velocity is 2*pi*f rad/s"
        )
    if given != wanted:
        raise ValueError(f"{text!r} has an angle unit: expected {unit}")
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number")
    return value
