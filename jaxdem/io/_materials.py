r"""Materials as files: a parameter set in SI units with the source of each value (TOML).

The built-in presets are such files, shipped in `jaxdem/io/materials/` (`limestone`, the paper's;
`ammonium-fluorescein-silicon`; `psl-quartz`); `jaxdem materials` lists them with their
sources, `--material NAME|PATH.toml` and `load_material(path)` read one. The format:

```toml
name = "my-powder"                       # optional; the file's stem otherwise
description = "one line"                 # optional
source = "where the set comes from"      # optional
base = "limestone"                       # optional: a preset that fills the fields not given

[parameters]                             # any field of jaxdem.Params, SI units
youngs_modulus = 70e9                    # a number in SI, or a quantity with a unit:
r_eff = "0.3 um"                         #   strings are parsed with pint (the [io] extra)
surface_energy = 0.05

[target]                                 # optional: the second body (sphere or wall)
youngs_modulus = "182 GPa"               # -> target_youngs_modulus
poisson_ratio = 0.3                      # -> target_poisson_ratio

[sources]                                # optional: the source of each value
youngs_modulus = "Pasha et al. 2014, Table 1"
```

Every value is validated as the command-line flags are (`jaxdem.check_params`), and an unknown
key, a missing field (without `base`) or a value that is not a number is refused naming the
file and the key. The target's constants follow the particle's unless given (one material).
"""

from __future__ import annotations

import functools
import math
import pathlib
import tomllib
from typing import Any, NamedTuple

from .._params import PARAM_NAMES, TARGET_FOLLOWS, UNITS, Params, as_array, check_params

#: The folder of the built-in presets.
PRESET_DIR = pathlib.Path(__file__).resolve().parent / "materials"

_TARGET_KEYS = {"youngs_modulus": "target_youngs_modulus", "poisson_ratio": "target_poisson_ratio"}
_TOP_KEYS = {"name", "description", "source", "base", "parameters", "target", "sources"}


class Material(NamedTuple):
    """A material file: its `name`, `description`, `source`, the SI `values` it gives (field →
    float; the target's constants under their `Params` names), the `sources` of the values and
    the `path` it was read from."""

    name: str
    description: str
    source: str
    values: dict[str, float]
    sources: dict[str, str]
    path: pathlib.Path


def preset_names() -> tuple[str, ...]:
    """The names of the built-in presets, the paper's limestone first."""
    names = sorted(p.stem for p in PRESET_DIR.glob("*.toml"))
    return tuple(sorted(names, key=lambda n: n != "limestone"))


def _si(value: Any, field: str, where: str) -> float:
    """A number (SI) or a quantity string with a unit, converted to the field's SI unit;
    `ValueError` naming `where` (the file and table) and the `field` for anything else: not a
    number, a unit without a number, a value too large for a float (TOML's integers have no
    bound: a 400-digit one)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{where}: {field} must be a number in {UNITS[field]}, got {value!r}")
    if isinstance(value, str):
        from ._units import to_si  # pint, the [io] extra

        try:
            return to_si(value, UNITS[field])
        except ValueError as err:
            raise ValueError(f"{where}: {field}: {err}") from None
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        shown = (
            f"{str(value)[:12]}... ({len(str(value))} digits)" if len(str(value)) > 20 else value
        )
        raise ValueError(f"{where}: {field}: {shown} is not a finite number in {UNITS[field]}")
    return number


def _read_toml(path: pathlib.Path) -> dict[str, Any]:
    """The TOML table of the file `path`; `ValueError` naming it when it is missing, a folder,
    unreadable, not UTF-8 or not TOML."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ValueError(f"material file {str(path)!r} not found") from None
    except IsADirectoryError:
        raise ValueError(f"material file {str(path)!r} is a folder, not a file") from None
    except UnicodeDecodeError as err:
        raise ValueError(
            f"{path}: not UTF-8 text (byte {err.start}); save the file as UTF-8"
        ) from None
    except OSError as err:
        raise ValueError(f"material file {str(path)!r}: cannot read it: {err.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML ({err})") from None


def _table(data: dict[str, Any], name: str, path: pathlib.Path) -> dict[str, Any]:
    """The table `[name]` of a material file (empty if absent); `ValueError` if it is not one."""
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise ValueError(
            f"{path}: {name} must be a table ([{name}] with one key per line), got {table!r}"
        )
    return table


def _text(data: dict[str, Any], key: str, path: pathlib.Path, default: str = "") -> str:
    """The string `key` of a material file; `ValueError` naming it if it is not a string."""
    value = data.get(key, default)
    if not isinstance(value, str):
        raise ValueError(f"{path}: {key} must be a string, got {value!r}")
    return value


def read_material(path: str | pathlib.Path) -> Material:
    """Read a material file (module docstring); raises `ValueError` naming the file and key."""
    path = pathlib.Path(path)
    data = _read_toml(path)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    values: dict[str, float] = {}
    if "base" in data:
        try:
            values.update(load_preset(_text(data, "base", path)).values)
        except ValueError as err:
            raise ValueError(f"{path}: base: {err}") from None
    params, target = _table(data, "parameters", path), _table(data, "target", path)
    sources = _table(data, "sources", path)
    for key, value in sources.items():
        if not isinstance(value, str):
            raise ValueError(f"{path} [sources]: {key} must be a string, got {value!r}")
    bad = sorted(set(params) - set(PARAM_NAMES))
    if bad:
        raise ValueError(f"{path}: [parameters] has unknown field(s) {bad}; allowed: {PARAM_NAMES}")
    bad = sorted(set(target) - set(_TARGET_KEYS))
    if bad:
        raise ValueError(
            f"{path}: [target] has unknown key(s) {bad}; allowed: {sorted(_TARGET_KEYS)}"
        )
    for key, value in params.items():
        values[key] = _si(value, key, f"{path} [parameters]")
    for key, value in target.items():
        values[_TARGET_KEYS[key]] = _si(value, _TARGET_KEYS[key], f"{path} [target]")
    optional = set(TARGET_FOLLOWS)
    missing = [n for n in PARAM_NAMES if n not in values and n not in optional]
    if missing:
        raise ValueError(
            f'{path}: [parameters] misses {missing} (give them, or base = "limestone" to take '
            "the others from a preset)"
        )
    return Material(
        name=_text(data, "name", path, path.stem),
        description=_text(data, "description", path),
        source=_text(data, "source", path),
        values=values,
        sources=dict(sources),
        path=path,
    )


@functools.cache
def load_preset(name: str) -> Material:
    """The built-in preset `name` (`preset_names()`), read once."""
    if name not in preset_names():
        raise ValueError(f"material must be one of {preset_names()} or a .toml file, got {name!r}")
    return read_material(PRESET_DIR / f"{name}.toml")


def material_params(material: Material, overrides: dict[str, Any]) -> Params:
    """`Params` from a material and the user's overrides (validated); the target's constants
    follow the particle's where neither the file nor the user gives them."""
    unknown = set(overrides) - set(PARAM_NAMES)
    if unknown:
        raise TypeError(
            f"{material.name}: unknown parameter(s) {sorted(unknown)}; allowed: {list(PARAM_NAMES)}"
        )
    merged = {**material.values, **overrides}
    for target, particle in TARGET_FOLLOWS.items():
        if target not in overrides and target not in material.values:
            merged[target] = merged[particle]
    params = Params(**{k: as_array(merged[k]) for k in PARAM_NAMES})
    try:
        check_params(params)
    except ValueError as err:
        # A value of the file's (not one of the overrides) is refused naming the file.
        named = str(err).split(" ", 1)[0]
        if named in overrides or named == "kappa_p" and "kappa_a" in overrides:
            raise
        raise ValueError(f"{material.path}: {err}") from None
    return params


def load_material(path_or_name: str | pathlib.Path, **overrides: Any) -> Params:
    """The `Params` of a material file (a path ending in `.toml`) or of a built-in preset (a
    name), with `overrides` (any field of `Params`, SI)."""
    text = str(path_or_name)
    if text.endswith(".toml"):
        material = read_material(path_or_name)
    else:
        material = load_preset(text)
    return material_params(material, overrides)


def material(name: str, **overrides: Any) -> Params:
    """The built-in preset `name` (`"limestone"` is the paper's) with `overrides`, any field of
    `Params` as a keyword; `jaxdem.load_material` also reads files."""
    return material_params(load_preset(name), overrides)


def limestone(**overrides: Any) -> Params:
    r"""The limestone preset of the paper (section "Numerical investigation"), docs/model.md §7
    (`jaxdem/io/materials/limestone.toml`).

    From the paper: $F_{h0} = -2.64$ nN, $p_f = 300$ MPa, $\kappa_p = 0.153$, $\kappa_A = 5/6$,
    $R^{eff} = 0.3$ µm (two identical spheres), $\alpha_d = 0.2$.

    **Assumed** (the paper does not give them; every one can be overridden):
    $E = 70$ GPa, $\nu = 0.3$, $\rho = 2710$ kg/m³ (calcite), $|a_F0| = 0.4$ nm.
    Derived: $w = |F_{h0}|/(2\pi\cdot 0.3\,\mu m) = 1.40$ mJ/m² (the DMT pull-off equal to the
    paper's $F_{h0}$; only the JKR, DMT and Thornton–Ning laws use it).

    Note (docs/model.md §7): with these numbers $F_{h0} = \pi R^{eff}\kappa_p p_f |a_{F0}|$ would
    need $|a_{F0}| \approx 0.06$ nm at $R^{eff} = 0.3$ µm, so the paper's $F_{h0}$ was probably
    taken for another size; jaxdem keeps the paper's values as printed.

    **Arguments:** any field of `Params` as a keyword. The target's modulus and Poisson ratio
    follow the particle's unless given (one material). Values may be arrays or traced values;
    concrete values are validated.
    """
    return material("limestone", **overrides)


class _Sources(dict):
    """`MATERIAL_SOURCES[name]`: where a built-in preset's values come from (read on use)."""

    def __missing__(self, name: str) -> str:
        return load_preset(name).source


#: The source of each built-in preset, by name.
MATERIAL_SOURCES = _Sources()
