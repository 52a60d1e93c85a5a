"""`--restitution E` on every command that takes it: alpha_d from the exact inverse for the
non-adhesive Hertz–Tsuji law (`jaxdem.damping_from_restitution`), refused, naming the flag to
change, where the contact is adhesive or plastic (an edge module: it imports the core lazily).
"""

from __future__ import annotations

import argparse
import math

from ._common import UserError

#: The normal laws whose non-adhesive limit is Hertz + Tsuji, and the parameter that makes
#: each adhesive (its flag, and a test that it is: `F_h0 < 0`, `w > 0`).
HERTZ_TSUJI_LAWS = {"elastic": "adhesion_force", "dmt": "surface_energy"}
_ADHESION = {
    "elastic": "adhesion_force",
    "elastic-plastic": "adhesion_force",
    "jkr": "surface_energy",
    "dmt": "surface_energy",
    "thornton-ning": "surface_energy",
}


def adhesion_problem(model_name: str, params) -> str:
    """Why `params` make the `model_name` contact adhesive (`F_h0 < 0`, `w > 0`), else ''."""
    names = [_ADHESION[model_name]] if model_name in _ADHESION else list(set(_ADHESION.values()))
    for name in names:
        value = float(getattr(params, name))
        if (name == "adhesion_force" and value < 0) or (name == "surface_energy" and value > 0):
            sign = "< 0" if name == "adhesion_force" else "> 0"
            flag = "--" + name.replace("_", "-")
            return f"{name} = {value:g} {sign}: give {flag} 0"
    return ""


def hertz_tsuji_problem(model, params) -> str:
    """Why the normal law of `model` with `params` is not the non-adhesive Hertz–Tsuji law, or
    ''."""
    if model.name not in HERTZ_TSUJI_LAWS:
        what = {"jkr": "always adhesive", "elastic-plastic": "plastic", "thornton-ning": "plastic"}
        kind = what.get(model.name, "not the Hertz-Tsuji law")
        return f"--model {model.name} is {kind}: use --model elastic or dmt"
    adhesive = adhesion_problem(model.name, params)
    return f"the contact is adhesive ({adhesive})" if adhesive else ""


def restitution_damping(args: argparse.Namespace, model, params):
    """`params` with `alpha_d` from `--restitution` (the exact inverse for Hertz–Tsuji,
    `damping_from_restitution`), refused where the law is adhesive or plastic; `params` as
    they are without the flag."""
    if args.restitution is None:
        return params
    check_restitution(args)
    problem = hertz_tsuji_problem(model, params)
    if problem:
        raise UserError(
            f"--restitution {args.restitution:g}: the exact inverse holds for the non-adhesive "
            f"Hertz-Tsuji law only, and {problem} (or fit alpha_d with `jaxdem calibrate "
            "--target-restitution E`)"
        )
    from .._params import damping_from_restitution

    return params._replace(alpha_d=float(damping_from_restitution(args.restitution)))


def check_restitution(args: argparse.Namespace) -> None:
    """`--restitution` in (0, 1], and not beside `--alpha-d` (one line naming them if not)."""
    e = args.restitution
    if not (math.isfinite(e) and 0 < e <= 1):
        raise UserError(f"--restitution must be in (0, 1], got {e:g}")
    if args.alpha_d is not None:
        raise UserError("give --restitution or --alpha-d, not both")
