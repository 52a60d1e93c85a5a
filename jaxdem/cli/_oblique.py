r"""The oblique impact on the command line: `jaxdem impact --angle DEG --friction MU` and
`jaxdem sweep --angle-range A:B:N --friction MU` (an edge module: it imports the core lazily;
`_main` and `_sweep` call it, it calls neither).

The flags map onto `jaxdem.studies.oblique_impact` (a sphere on a flat target, docs/model.md §9)
as `MAPPING` says (printed in the epilog of `jaxdem impact --help`, hence in the command-line
reference of the docs): the binary contact of the material flags becomes the equivalent sphere
on a flat, radius $R^{eff}$ and mass $m^{eff}$, so that the normal motion is the head-on
impact's for the same flags.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ._common import (
    UserError,
    _float,
    json_number,
    params_dict,
    params_from_args,
    quantity,
    range_spec,
)
from ._restitution import adhesion_problem, check_restitution, restitution_damping

#: How the flags become `oblique_impact`'s arguments (the epilog of `jaxdem impact --help`).
MAPPING = """\
oblique impact (--angle, --friction, --omega0 or --tangential-model given): a sphere on a flat
target (docs/model.md section 9), solved by diffrax with stick/slip as events. The flags map
onto jaxdem.studies.oblique_impact as:
  --v0                   the speed |V| of the centre: V_n = |V| cos(angle), V_t = |V| sin(angle)
  --angle                incidence angle from the normal, degrees (or "0.3 rad"), in [0, 90)
  --friction             Coulomb friction coefficient mu (>= 0), required
  --omega0               spin before the impact (rad/s, > 0: top spin for V_t > 0), default 0
  --r-eff                radius R of the sphere
  --density, --mass-factor
                         density = mass_factor * density: the sphere's mass is m_eff, so the
                         normal motion is the head-on impact's; with mass_factor != 1 (a pair,
                         the presets' case) the results are the pair's relative motion, and
                         omega0 and angular_velocity are (R1 w1 + R2 w2)/R_eff (--mass-factor 1:
                         one sphere on a wall); moment of inertia 0.4 m R^2 (solid sphere)
  --youngs-modulus, --poisson-ratio
                         the sphere's E and nu
  --target-youngs-modulus, --target-poisson-ratio
                         the target's (default: the particle's, as for a normal impact;
                         --target-youngs-modulus inf: a rigid target, the suite's planes)
  --restitution E        alpha_d from the exact inverse for Hertz-Tsuji (damping_from_restitution),
                         else --alpha-d (or the material's alpha_d); refused where w > 0
  --tangential-model     mindlin-rescaled (default), mindlin-total or linear-history
  --tangential-stiffness-ratio S
                         k_t = S * 8 G* a (default 1: Mindlin's no-slip stiffness), S > 0
  --model                the normal law: elastic (Hertz + Tsuji, the default here; with
                         --adhesion-force 0), dmt (K d^3/2 - 2 pi w R; --vdw-tail: with the
                         van der Waals tail across the gap, z0 = --separation) or
                         jkr (--detachment displacement, the default, or force), both with
                         --surface-energy w and
                         Thornton's adhesive cap mu|F_ne + 2 F_pulloff|; plastic laws are refused
The JSON holds every ObliqueOutcome field (normal_restitution, tangential_restitution,
angular_velocity, contact_point_velocity_ratio, rebound_angle, sliding, stuck, contact_time,
max_overlap, energies, energy_residual, converged, ...), status (detached, stuck: captured by
adhesion, the restitutions null; undecided) and valid/invalid; an unconverged solve is
valid = false (reason unconverged) and exits with status 1.
"""

#: The largest oblique sweep: one vmapped solve holds all of it.
MAX_OBLIQUE_IMPACTS = 65536
INERTIA_FACTOR = 0.4


def add_oblique_arguments(parser: argparse.ArgumentParser, sweep: bool = False) -> None:
    """`--angle`, `--friction`, `--omega0`, `--restitution`, `--tangential-model` (and, for
    `sweep`, `--angle-range`)."""
    from ..contact import TANGENTIAL_LAWS

    parser.add_argument(
        "--angle",
        type=quantity("deg"),
        default=None,
        metavar="DEG",
        help="oblique impact: incidence angle from the normal (degrees, or a quantity such as "
        "'0.3 rad'), in [0, 90); needs --friction",
    )
    if sweep:
        parser.add_argument(
            "--angle-range",
            type=_angle_range,
            default=None,
            metavar="SPEC",
            help="oblique sweep: angles (degrees): A:B:N (N linearly spaced angles; "
            "A:B:N:log log-spaced) or a list x1,x2,...",
        )
    parser.add_argument(
        "--friction",
        type=_float,
        default=None,
        metavar="MU",
        help="oblique impact: Coulomb friction coefficient mu (>= 0)",
    )
    parser.add_argument(
        "--omega0",
        type=quantity("rad/s"),
        default=None,
        metavar="W",
        help="oblique impact: spin before the impact (rad/s, default 0)",
    )
    if sweep:
        for flag, unit, what in (("friction", "", "friction coefficients"),
                                 ("omega0", "rad/s", "spins (rad/s)")):  # fmt: skip
            parser.add_argument(
                f"--{flag}-range",
                type=_linear_range(unit),
                default=None,
                metavar="SPEC",
                help=f"oblique sweep: {what}: A:B:N (linear) or a list x1,x2,... "
                f"(--{flag}-range=SPEC where SPEC starts with '-')",
            )
    parser.add_argument(
        "--restitution",
        type=_float,
        default=None,
        metavar="E",
        help="set alpha_d from the exact inverse for a non-adhesive Hertz-Tsuji contact, "
        "e in (0, 1] (refused where the contact is adhesive or plastic)",
    )
    parser.add_argument(
        "--tangential-model",
        choices=list(TANGENTIAL_LAWS),
        default=None,
        help="oblique impact: the tangential law (default mindlin-rescaled)",
    )
    parser.add_argument(
        "--tangential-stiffness-ratio",
        type=_float,
        default=None,
        metavar="S",
        help="oblique impact: the factor S > 0 on the tangential stiffness, k_t = S 8G*a "
        "(default 1, Mindlin's)",
    )


def _angle_range(text: str):
    """An angle grid (degrees): `A:B:N` is linear, unlike the other ranges (an angle range
    starts at 0 more often than not)."""
    return _linear_range("deg")(text)


def _linear_range(unit: str):
    """A grid whose `A:B:N` is linear (angles, frictions and spins start at 0 or cross it)."""

    def parse(text: str):
        return range_spec(unit)(text + ":lin" if text.count(":") == 2 else text)

    return parse


def is_oblique(args: argparse.Namespace) -> bool:
    """Whether the flags ask for an oblique impact."""
    names = ("angle", "angle_range", "friction", "friction_range", "omega0", "omega0_range",
             "tangential_model", "tangential_stiffness_ratio")  # fmt: skip
    return any(getattr(args, n, None) is not None for n in names)


# ----------------------------------------------------------------------------------------------
# Checks (before any computation) and the mapping onto oblique_impact.


#: The normal laws of the oblique solve, by the head-on model name, and the law they report.
OBLIQUE_LAWS = {"elastic": "hertz-tsuji", "dmt": "dmt-tsuji", "jkr": "jkr-tsuji"}


def oblique_law_problem(model, params) -> str:
    """Why the oblique solve cannot take `model` with `params`, or ''."""
    if model.name not in OBLIQUE_LAWS:
        return f"--model {model.name} is plastic: use --model elastic, dmt or jkr"
    if model.name == "elastic":
        adhesive = adhesion_problem("elastic", params)
        return (
            f"the elastic law is adhesive here ({adhesive}): use --model dmt or jkr"
            if (adhesive)
            else ""
        )
    return ""


def _check_flags(args: argparse.Namespace) -> None:
    """The oblique flags' own checks, and the flags the oblique path does not take."""
    if args.friction is None:
        raise UserError(
            "an oblique impact (--angle, --omega0, --tangential-model, "
            "--tangential-stiffness-ratio) needs --friction MU"
        )
    if not (math.isfinite(args.friction) and args.friction >= 0):
        raise UserError(f"--friction must be a finite number >= 0, got {args.friction:g}")
    if args.angle is not None:
        check_angles("--angle", [args.angle])
    s = args.tangential_stiffness_ratio
    if s is not None and not (math.isfinite(s) and s > 0):
        raise UserError(f"--tangential-stiffness-ratio must be a finite number > 0, got {s:g}")
    if args.restitution is not None:
        check_restitution(args)
    gear = getattr(args, "solver", None) == "gear"
    rigid = math.isinf(args.target_youngs_modulus or 0.0)
    tomas = (
        "it is an option of Tomas' plastic law; the oblique normal laws are Hertz-Tsuji, DMT "
        "and JKR"
    )
    not_taken = {  # flag: (given, why the oblique impact does not take it)
        "--steps-per-contact": (
            args.steps_per_contact is not None and not gear,
            "its default solve is diffrax's adaptive one (rtol 1e-10), no Gear steps (give "
            "--solver gear for Gear's)",
        ),
        "--plot": (getattr(args, "plot", None) is not None, "it has no plot so far"),
        "--chunk-size": (
            getattr(args, "chunk_size", None) is not None,
            "the oblique sweep is one vmapped solve",
        ),
        "--yield-law": (getattr(args, "yield_law", None) is not None, tomas),
        "--damping-overlap": (getattr(args, "damping_overlap", None) is not None, tomas),
        "--adhesion-scaling": (
            getattr(args, "adhesion_scaling", None) is not None,
            "it scales F_h0 over an --r-eff-range, and the oblique sweep takes no parameter ranges",
        ),
        "--target-poisson-ratio": (
            rigid and args.target_poisson_ratio is not None,
            "a rigid target (--target-youngs-modulus inf) has no Poisson ratio that enters",
        ),
        "--separation": (
            (args.model or "elastic") == "elastic" and args.separation is not None,
            "its elastic law is Hertz-Tsuji, without the jump-in range (DMT's van der Waals "
            "tail takes it: --model dmt --vdw-tail)",
        ),
    }
    for flag, (given, why) in not_taken.items():
        if given:
            raise UserError(f"{flag} is not taken by the oblique impact: {why}")


def check_angles(flag: str, angles) -> None:
    """Every angle in [0, 90) degrees, else one line naming `flag`."""
    import numpy as np

    a = np.asarray(angles, dtype=float)
    bad = a[~((a >= 0) & (a < 90))]
    if bad.size:
        raise UserError(f"{flag} must be in [0, 90) degrees from the normal, got {float(bad[0]):g}")


def oblique_setup(args: argparse.Namespace):
    """Check the flags of an oblique impact (before any computation) and map them: the
    `Params`, the normal `ContactModel`, the keywords of `oblique_impact` and the settings to
    report."""
    from ..studies import DEFAULT_STEPS_PER_CONTACT
    from ._common import contact_model

    _check_flags(args)
    rigid = math.isinf(args.target_youngs_modulus or 0.0)
    params = params_from_args(args, rigid_target=True)
    args.model = args.model or "elastic"  # the oblique path's default normal law
    model = contact_model(args)
    problem = oblique_law_problem(model, params)
    if problem:
        raise UserError("the oblique impact's normal law: " + problem)
    if model.name == "jkr" and not float(params.surface_energy) > 0:
        raise UserError(
            f"--surface-energy must be > 0 J/m^2 for --model jkr, got {float(params.surface_energy):g}"
        )
    if args.v0 is not None and not args.v0 > 0:
        raise UserError(f"--v0 must be > 0 m/s, got {args.v0:g}")
    alpha = restitution_damping(args, model, params).alpha_d
    params = params._replace(alpha_d=alpha)
    tangential = args.tangential_model or "mindlin-rescaled"
    kwargs = dict(
        radius=float(params.r_eff),
        density=float(params.density) * float(params.mass_factor),
        youngs_modulus=float(params.youngs_modulus),
        poisson_ratio=float(params.poisson_ratio),
        target_youngs_modulus=math.inf if rigid else float(params.target_youngs_modulus),
        target_poisson_ratio=float(params.target_poisson_ratio),
        alpha_d=float(alpha),
        omega0=args.omega0 or 0.0,
        inertia_factor=INERTIA_FACTOR,
        tangential=tangential,
        model=model.name,
        stiffness_ratio=args.tangential_stiffness_ratio or 1.0,
        solver=getattr(args, "solver", None) or "diffrax",
    )
    if args.steps_per_contact is not None:
        kwargs["steps_per_contact"] = args.steps_per_contact
    if model.name != "elastic":
        kwargs["surface_energy"] = float(params.surface_energy)
    if model.name == "jkr":
        kwargs["detachment"] = model.detachment
    if getattr(model, "tail", False):
        kwargs["separation"] = float(params.separation)
        kwargs["cutoff"] = float(model.cutoff)
    mass = 4.0 / 3.0 * math.pi * kwargs["density"] * kwargs["radius"] ** 3
    # The options the oblique solve reads (the head-on elastic law's Tomas options it does not).
    options = {k: v for k, v in model.options().items() if k in ("detachment", "tail", "cutoff")}
    settings = dict(
        model=model.name,
        **options,
        normal_law=OBLIQUE_LAWS[model.name],
        tangential_model=tangential,
        tangential_stiffness_ratio=kwargs["stiffness_ratio"],
        solver=kwargs["solver"],
        steps_per_contact=kwargs.get("steps_per_contact", DEFAULT_STEPS_PER_CONTACT)
        if kwargs["solver"] == "gear"
        else None,
        restitution_set=args.restitution,
        inertia_factor=INERTIA_FACTOR,
        sphere_radius=kwargs["radius"],
        sphere_mass=mass,
        rigid_target=rigid,
    )
    return params, kwargs, settings


def oblique_notes(command: str, params, args: argparse.Namespace | None = None) -> None:
    """The oblique impact's notes on stderr. Where the material is a pair (`mass_factor != 1`):
    what the sphere on a flat stands for (called once every check has passed, just before the solve); with the
    `args` of one set of parameters (not a sweep's ranges), the Tabor note of `jaxdem impact`
    too, where the normal law is adhesive and Tabor's parameter is outside its range."""
    if args is not None:
        from ._common import contact_model, tabor_note

        if math.isinf(args.target_youngs_modulus or 0.0):  # (the Params keep the preset's)
            params = params._replace(target_youngs_modulus=math.inf)
        note = tabor_note(contact_model(args), params)
        if note:
            sys.stderr.write(f"jaxdem {command}: note: {note}\n")
    if float(params.mass_factor) != 1.0:
        sys.stderr.write(
            f"jaxdem {command}: note: mass_factor = {float(params.mass_factor):g} (a pair): "
            "the oblique impact is solved for the equivalent sphere on a flat (R_eff, m_eff), "
            "so velocities are relative and omega0, angular_velocity are (R1 w1 + R2 w2)/R_eff "
            "(--mass-factor 1: a sphere on a wall)\n"
        )


def reported_params(params, rigid: bool) -> dict[str, Any]:
    """`params_dict`, with the rigid target's modulus as null (JSON has no inf)."""
    values = params_dict(params)
    if rigid:  # (its Poisson ratio does not enter either)
        values["target_youngs_modulus"] = values["target_poisson_ratio"] = None
    return values


# ----------------------------------------------------------------------------------------------
# Outcomes.


def validity(out, radius: float):
    """(`valid`, `reasons`) of a (batch of) `ObliqueOutcome`: converged, within the small-strain
    limit, an energy balance that closes (`jaxdem.ENERGY_TOLERANCE`); `reasons` a tuple of
    boolean arrays by name (`unconverged`, `strain`, `energy`)."""
    import numpy as np

    from ..contact import SMALL_STRAIN_LIMIT
    from ..studies import ENERGY_TOLERANCE

    reasons = {
        "unconverged": ~np.asarray(out.converged, dtype=bool),
        "strain": ~(np.asarray(out.max_overlap) / radius <= SMALL_STRAIN_LIMIT),
        "energy": ~(np.abs(np.asarray(out.energy_residual)) <= ENERGY_TOLERANCE),
    }
    valid = ~np.logical_or.reduce(list(reasons.values()))
    return valid, reasons


def outcome_status(out) -> str:
    """'stuck' (captured by adhesion), 'detached' or 'undecided' (not converged)."""
    if not bool(out.converged):
        return "undecided"
    return "stuck" if bool(out.stuck) else "detached"


def outcome_values(out) -> dict[str, Any]:
    """One `ObliqueOutcome` as JSON values (bools, ints, floats; NaN as null)."""
    import numpy as np

    values = {}
    for name, x in zip(out._fields, out, strict=True):
        a = np.asarray(x)
        if a.dtype == bool:
            values[name] = bool(a)
        elif np.issubdtype(a.dtype, np.integer):
            values[name] = int(a)
        else:
            values[name] = json_number(a)
    return values


# ----------------------------------------------------------------------------------------------
# jaxdem impact --angle ...


def run_oblique_impact(args: argparse.Namespace) -> int:
    """`jaxdem impact` with the oblique flags: one solve, printed (JSON with `--json`); exit
    status 1 where it did not converge (then `valid` is false, reason `unconverged`)."""
    import numpy as np

    from ._common import print_json, warn_invalid

    params, kwargs, settings = oblique_setup(args)
    angle = 0.0 if args.angle is None else args.angle
    from ..studies import oblique_impact

    oblique_notes(args.command, params, args)
    out = oblique_impact(args.v0, angle, args.friction, **kwargs)
    valid, reasons = validity(out, kwargs["radius"])
    invalid = [name for name, flag in reasons.items() if bool(flag)]
    result = {
        "status": outcome_status(out),
        "valid": bool(valid),
        "invalid": invalid,
        **outcome_values(out),
    }
    if invalid:
        ratio = float(np.asarray(out.max_overlap)) / kwargs["radius"]
        warn_invalid(args.command, 1, 1, ratio, tuple(invalid))
    inputs = dict(v0=args.v0, angle=angle, friction=args.friction, omega0=kwargs["omega0"])
    if args.json:
        print_json(
            {
                **result,
                **inputs,
                **settings,
                "alpha_d": kwargs["alpha_d"],
                "params": reported_params(params, settings["rigid_target"]),
            }
        )
    else:
        _print_oblique(result, inputs, settings, kwargs)
    return 0 if bool(out.converged) else 1


def _print_oblique(r: dict, inputs: dict, settings: dict, kwargs: dict) -> None:
    def num(x, fmt):
        return "undefined" if x is None else format(x, fmt)

    target = "rigid" if settings["rigid_target"] else f"E2 = {kwargs['target_youngs_modulus']:g} Pa"
    e_set = settings["restitution_set"]
    print(
        f"oblique impact ({settings['normal_law']}, {settings['tangential_model']}) at "
        f"|V| = {inputs['v0']:g} m/s, angle = {inputs['angle']:g} deg, mu = {inputs['friction']:g}, "
        f"omega0 = {inputs['omega0']:g} rad/s"
    )
    print(
        f"  sphere             R = {kwargs['radius']:g} m, m = {settings['sphere_mass']:.4g} kg, "
        f"alpha_d = {kwargs['alpha_d']:.6g}"
        + ("" if e_set is None else f" (e = {e_set:g})")
        + f"; target {target}"
    )
    rows = [
        ("normal restitution", num(r["normal_restitution"], ".6f")),
        ("tangential e_t", num(r["tangential_restitution"], ".6f") + "  (V't/V_t, centre)"),
        ("angular velocity", num(r["angular_velocity"], ".6g") + " rad/s"),
        ("V'c/V_c", num(r["contact_point_velocity_ratio"], ".6f") + "  (contact point)"),
        ("rebound angle", num(r["rebound_angle"], ".4f") + " deg (centre), "
         + num(r["contact_rebound_angle"], ".4f") + " deg (contact point)"),
        ("sliding", "yes" if r["sliding"] else "no"),
        ("stuck", "yes (captured by adhesion: no rebound)" if r["stuck"] else "no"),
        ("contact time", num(r["contact_time"], ".4e") + " s"),
        ("max overlap", num(r["max_overlap"], ".4e") + " m"),
        ("energy: damping", num(r["energy_damping"], ".4e") + " J, friction "
         + num(r["energy_friction"], ".4e") + " J (slipping " + num(r["energy_slip"], ".4e") + " J)"),
        ("energy residual", num(r["energy_residual"], ".3g") + " of the kinetic energy in"),
        ("converged", ("yes" if r["converged"] else "NO") + f" ({r['n_phases']} phases)"),
        ("valid", "yes" if r["valid"] else f"NO ({', '.join(r['invalid'])})"),
    ]  # fmt: skip
    for label, text in rows:
        print(f"  {label:<18} {text}")
