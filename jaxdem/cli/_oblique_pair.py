r"""Two spheres on the command line: `jaxdem impact --v0 V --angle DEG --friction MU --radius-1 R1
--radius-2 R2 [--density-2 RHO2] [--omega0-2 W2]` (an edge module: `_main` calls it).

Sphere 1 moves at $|V|$ = `--v0` at `--angle` from the line of centres and spins at `--omega0`;
sphere 2 is at rest (the frame of the target sphere: any other follows by a Galilean shift) and
spins at `--omega0-2`. The solve is `jaxdem.studies.oblique_impact_pair`, the exact reduction to
one sphere on a flat (docs/model.md §9.7a); the JSON holds its relative outcome, as
`jaxdem impact --angle` prints a wall's, and each sphere's velocities after the impact.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from ._common import UserError, quantity
from ._oblique import INERTIA_FACTOR, oblique_setup, outcome_status, outcome_values, validity

#: How the flags map (the epilog of `jaxdem impact --help`, after `MAPPING`).
PAIR_MAPPING = """\
two spheres (--radius-1 and --radius-2 given; an oblique impact, so --friction too):
  --radius-1, --radius-2 the spheres' radii (m; --radius-2 inf: a flat), in place of --r-eff and
                         --mass-factor (refused with them): R* = R1 R2/(R1 + R2), m* likewise
  --density, --density-2 their densities (kg/m^3; --density-2 defaults to --density)
  --youngs-modulus, --poisson-ratio; --target-youngs-modulus, --target-poisson-ratio
                         sphere 1's and sphere 2's elastic constants
  --v0, --angle, --omega0
                         sphere 1's speed, its incidence angle from the line of centres and its
                         spin; sphere 2 is at rest, spinning at --omega0-2 (rad/s, default 0),
                         both spins about the same axis (docs/model.md section 9.7a)
The JSON adds sphere_1 and sphere_2: normal_velocity (along the line of centres, from 1 to 2),
tangential_velocity and angular_velocity after the impact; the other fields are the relative
motion's (angular_velocity: (R1 w1 + R2 w2)/R*).
"""

_FLAGS = ("radius_1", "radius_2", "density_2", "omega0_2")

#: Each sphere's velocities after the impact (`ObliquePairOutcome`'s `NAME_1`, `NAME_2`).
SPHERE_FIELDS = ("normal_velocity", "tangential_velocity", "angular_velocity")


def add_pair_arguments(parser: argparse.ArgumentParser) -> None:
    """`--radius-1`, `--radius-2`, `--density-2`, `--omega0-2`."""
    for flag, unit, text in (
        ("radius-1", "m", "two spheres: sphere 1's radius (m, > 0)"),
        ("radius-2", "m", "two spheres: sphere 2's radius (m, > 0; inf: a flat)"),
        ("density-2", "kg/m^3", "two spheres: sphere 2's density (kg/m^3, default --density)"),
        ("omega0-2", "rad/s", "two spheres: sphere 2's spin before the impact (rad/s, default 0)"),
    ):
        parser.add_argument(
            f"--{flag}",
            type=quantity(unit, allow_inf=flag == "radius-2"),
            default=None,
            metavar="X",
            help=text,
        )


def is_pair(args: argparse.Namespace) -> bool:
    """Whether the flags ask for an impact of two spheres."""
    return any(getattr(args, name, None) is not None for name in _FLAGS)


def check_pair_flags(args: argparse.Namespace) -> None:
    """The two spheres' own checks (before any computation)."""
    for name in ("radius_1", "radius_2"):
        if getattr(args, name) is None:
            given = [f"--{n.replace('_', '-')}" for n in _FLAGS if getattr(args, n) is not None]
            raise UserError(f"two spheres ({', '.join(given)}) need --radius-1 and --radius-2")
    for name in ("r_eff", "mass_factor"):
        if getattr(args, name, None) is not None:
            flag = "--" + name.replace("_", "-")
            raise UserError(
                f"{flag} is not taken with --radius-1 and --radius-2: the pair's R* = R1 R2/(R1 + "
                "R2) and m* = m1 m2/(m1 + m2) follow from the spheres"
            )
    r1, r2 = args.radius_1, args.radius_2
    if not (math.isfinite(r1) and r1 > 0):
        raise UserError(f"--radius-1 must be a finite number > 0 m, got {r1:g}")
    if not r2 > 0:
        raise UserError(f"--radius-2 must be > 0 m (inf: a flat), got {r2:g}")
    rho = args.density_2
    if rho is not None and not (math.isfinite(rho) and rho > 0):
        raise UserError(f"--density-2 must be a finite number > 0 kg/m^3, got {rho:g}")
    w = args.omega0_2
    if w is not None and not math.isfinite(w):
        raise UserError(f"--omega0-2 must be finite (rad/s), got {w:g}")
    if w and math.isinf(r2):
        raise UserError("--omega0-2 must be 0 with --radius-2 inf (a flat does not spin)")


def solve_pair(args: argparse.Namespace, params, kwargs: dict, v0, angle, friction, omega_1):
    """`oblique_impact_pair` for the flags: sphere 1 at `v0` (m/s) and `angle` (deg) from the line
    of centres, spinning at `omega_1`, onto sphere 2 at rest spinning at `--omega0-2`, with
    `friction` (scalars or arrays of one shape), after `check_pair_flags`. Returns the outcome,
    the two masses and the settings the pair adds (R* is `sphere_radius`, m* `sphere_mass`)."""
    import numpy as np

    from ..studies import oblique_impact_pair

    r1, r2 = args.radius_1, args.radius_2
    rho1 = float(params.density)
    rho2 = rho1 if args.density_2 is None else args.density_2
    omega_2 = args.omega0_2 or 0.0
    shared = {k: kwargs[k] for k in kwargs if k not in _PER_SPHERE}
    theta = np.radians(angle)
    v1 = np.stack([v0 * np.cos(theta), v0 * np.sin(theta)], axis=-1)
    out = oblique_impact_pair(
        v1, np.zeros_like(v1), friction,
        radius_1=r1, radius_2=r2, density_1=rho1, density_2=rho2,
        youngs_modulus_1=kwargs["youngs_modulus"], youngs_modulus_2=kwargs["target_youngs_modulus"],
        poisson_ratio_1=kwargs["poisson_ratio"], poisson_ratio_2=kwargs["target_poisson_ratio"],
        omega_1=omega_1, omega_2=omega_2, inertia_factor_1=INERTIA_FACTOR,
        inertia_factor_2=INERTIA_FACTOR, **shared,
    )  # fmt: skip
    r_star = r1 / (1.0 + r1 / r2)
    masses = [4.0 / 3.0 * math.pi * rho * r**3 for rho, r in ((rho1, r1), (rho2, r2))]
    settings = dict(sphere_radius=r_star, sphere_mass=_reduced_mass(masses), radius_1=r1,
                    radius_2=_json(r2), density_1=rho1, density_2=rho2, omega0_2=omega_2)  # fmt: skip
    return out, masses, settings


def run_pair_impact(args: argparse.Namespace) -> int:
    """`jaxdem impact` with `--radius-1` and `--radius-2`: one solve of `oblique_impact_pair`,
    printed (JSON with `--json`); exit status 1 where it did not converge."""
    import numpy as np

    from ._common import print_json, warn_invalid

    check_pair_flags(args)
    params, kwargs, settings = oblique_setup(args)
    angle = 0.0 if args.angle is None else args.angle
    omega1 = kwargs["omega0"]
    out, masses, pair = solve_pair(args, params, kwargs, args.v0, angle, args.friction, omega1)
    r1, r2, r_star = args.radius_1, args.radius_2, pair["sphere_radius"]
    rel = out.relative
    valid, reasons = validity(rel, r_star)
    invalid = [name for name, flag in reasons.items() if bool(flag)]
    spheres = {
        f"sphere_{i}": {
            "radius": _json(r),
            "mass": _json(m),
            **{
                name: _json(float(np.asarray(getattr(out, f"{name}_{i}"))))
                for name in SPHERE_FIELDS
            },
        }
        for i, r, m in ((1, r1, masses[0]), (2, r2, masses[1]))
    }
    result = {"status": outcome_status(rel), "valid": bool(valid), "invalid": invalid,
              **outcome_values(rel), **spheres}  # fmt: skip
    if invalid:
        ratio = float(np.asarray(rel.max_overlap)) / r_star
        warn_invalid(args.command, 1, 1, ratio, tuple(invalid))
    inputs = dict(v0=args.v0, angle=angle, friction=args.friction, omega0=omega1,
                  omega0_2=pair["omega0_2"])  # fmt: skip
    settings |= {k: pair[k] for k in ("sphere_radius", "sphere_mass", "density_1", "density_2")}
    if args.json:
        # Each sphere's elastic constants (sphere 2's are the target flags'), and the normal
        # law's parameters the solve read (the preset's R_eff and mass factor do not apply).
        elastic = {"youngs_modulus_1": kwargs["youngs_modulus"],
                   "poisson_ratio_1": kwargs["poisson_ratio"],
                   "youngs_modulus_2": _json(kwargs["target_youngs_modulus"]),
                   "poisson_ratio_2": kwargs["target_poisson_ratio"]}  # fmt: skip
        law = {k: kwargs[k] for k in ("surface_energy", "separation") if k in kwargs}
        print_json({**result, **inputs, **settings, "alpha_d": kwargs["alpha_d"], **elastic,
                    **law})  # fmt: skip
    else:
        _print_pair(result, inputs, settings, kwargs)
    return 0 if bool(rel.converged) else 1


#: The keywords of `oblique_impact` that are each sphere's in the pair (given per sphere); the
#: pair passes the others on as they are (the normal law and its options, damping, friction
#: law, solver).
_PER_SPHERE = ("radius", "density", "youngs_modulus", "poisson_ratio", "target_youngs_modulus",
               "target_poisson_ratio", "omega0", "inertia_factor")  # fmt: skip


def _reduced_mass(masses: list[float]) -> float:
    m1, m2 = masses
    return m1 / (1.0 + m1 / m2)


def _json(x: float) -> Any:
    """A float for JSON (inf, a flat's radius and mass, as null)."""
    return x if math.isfinite(x) else None


def _print_pair(r: dict, inputs: dict, settings: dict, kwargs: dict) -> None:
    from ._oblique import _print_oblique

    _print_oblique(r, inputs, settings, {**kwargs, "radius": settings["sphere_radius"]})
    for i in (1, 2):
        s = r[f"sphere_{i}"]
        size = "a flat" if s["radius"] is None else f"R = {s['radius']:g} m, m = {s['mass']:.4g} kg"
        print(
            f"  {f'sphere {i} after':<18} v_n = {s['normal_velocity']:.6g} m/s, v_t = "
            f"{s['tangential_velocity']:.6g} m/s, omega = {s['angular_velocity']:.6g} rad/s ({size})"
        )
