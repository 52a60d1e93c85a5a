"""The `jaxdem` command line (an edge: it imports the core, never the reverse).

`jaxdem impact --v0 0.5 --json` prints one JSON object on stdout and nothing else. Every bad
input is refused with one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from ._common import (
    EXIT_USAGE,
    UserError,
    _float,
    _Parser,
    add_model_arguments,
    add_overwrite_argument,
    check_plot,
    contact_model,
    json_number,
    model_options,
    params_dict,
    params_from_args,
    print_json,
    quantity,
    tabor_note,
    warn_invalid,
)
from ._compare import add_compare
from ._fit import add_fit
from ._oblique import (
    MAPPING,
    add_oblique_arguments,
    is_oblique,
    run_oblique_impact,
)
from ._oblique_pair import PAIR_MAPPING, add_pair_arguments, is_pair, run_pair_impact
from ._reproduce import add_reproduce
from ._restitution import restitution_damping
from ._sweep import add_sweep
from ._vcs import add_vcs

# ----------------------------------------------------------------------------------------------
# jaxdem impact


def _add_impact(sub) -> None:
    p = sub.add_parser(
        "impact",
        help="simulate one normal or oblique impact",
        description="Simulate one normal impact of two adhesive particles (any contact law), "
        "or, with --angle/--friction/--omega0, one oblique impact of a sphere on a flat target "
        "(Hertz-Tsuji normal law, a tangential law, spin).",
        epilog=MAPPING + PAIR_MAPPING,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--v0",
        type=quantity("m/s"),
        required=True,
        metavar="V",
        help="impact velocity at the edge of the attraction range (m/s, > 0); of an oblique "
        "impact, the speed of the centre",
    )
    add_model_arguments(p, oblique=True)
    add_oblique_arguments(p)
    add_pair_arguments(p)
    p.add_argument(
        "--solver",
        choices=["gear", "diffrax"],
        default=None,
        help="integrator: of a normal impact gear (default) or the independent diffrax "
        "reference; of an oblique one diffrax (default) or gear (--steps-per-contact)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object, nothing else")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="draw the force-displacement loop and h(t) to this file",
    )
    add_overwrite_argument(p)
    p.set_defaults(run=_run_impact)


def _run_impact(args: argparse.Namespace) -> int:
    import numpy as np

    from ..studies import OUTCOME_FIELDS, STATUS_NAMES, impact, invalid_reasons

    if is_pair(args):
        return run_pair_impact(args)
    if is_oblique(args):
        return run_oblique_impact(args)
    params = params_from_args(args)
    # The contact model built once, from the flags: `impact` takes it as it is (and checks
    # v0, the one check of it), the note on Tabor's parameter reads it.
    model = contact_model(args)
    params = restitution_damping(args, model, params)  # alpha_d from --restitution, if given
    options = model_options(args, model=model)
    check_plot(args.plot, args.overwrite)
    args.solver = args.solver or "gear"
    if args.solver == "diffrax" and args.steps_per_contact is not None:
        raise UserError(
            "--steps-per-contact is Gear's: the diffrax reference is adaptive (rtol 1e-10), "
            "with no steps to set (give --solver gear, or leave the flag out)"
        )
    options["solver"] = args.solver
    steps = options["steps_per_contact"]
    if args.solver == "diffrax":
        options["steps_per_contact"] = None  # (reported as null: no Gear steps were taken)
    trajectory = args.plot is not None
    out = impact(
        params, args.v0, model, steps_per_contact=steps, trajectory=trajectory, solver=args.solver
    )
    status = STATUS_NAMES[int(np.asarray(out.status))]
    result = {"status": status}
    for name in OUTCOME_FIELDS:
        value = np.asarray(getattr(out, name))
        result[name] = bool(value) if value.dtype == bool else json_number(value)
    result["invalid"] = list(invalid_reasons(out.invalid))
    result["energy_final"] = json_number(out.energy_final)
    result["n_steps"] = int(out.n_steps)
    _print_impact(args, out, result, status, options, params, model)
    if args.plot is not None:  # after the result is printed: a failed write does not lose it
        from ..plot import plot_impact
        from ._common import save_plot

        title = f"{options['model']}, v0 = {args.v0:g} m/s, alpha_d = {float(params.alpha_d):g}"
        save_plot(plot_impact(out, title=title), args.plot, args.overwrite)
    return 0


def _print_impact(args, out, result: dict, status: str, options: dict, params, model) -> None:
    """The result of `jaxdem impact` on stdout (JSON with `--json`), its warnings on stderr."""
    import numpy as np

    from ..contact import SMALL_STRAIN_LIMIT

    if not result["valid"]:
        ratio = float(np.asarray(out.max_overlap)) / float(params.r_eff)
        warn_invalid(args.command, 1, 1, ratio, tuple(result["invalid"]))
    note = tabor_note(model, params)
    if note:
        sys.stderr.write(f"jaxdem impact: note: {note}\n")
    if args.json:
        print_json({**result, "v0": args.v0, **options, "params": params_dict(params)})
        return
    e = result["restitution"]
    print(
        f"{options['model']} impact at v0 = {args.v0:g} m/s, R_eff = {float(params.r_eff):g} m, "
        f"alpha_d = {float(params.alpha_d):g}"
    )
    print(f"  outcome            {status}")
    print(f"  restitution e      {'undecided' if e is None else f'{e:.6f}'}")
    print(f"  max overlap        {result['max_overlap']:.4e} m")
    print(
        f"  h_A                {result['detachment_overlap']:.4e} m  (yielded: {result['yielded']})"
    )
    print(f"  contact time       {result['contact_time']:.4e} s")
    print(
        f"  energy: damping    {result['energy_damping']:.4e} J, "
        f"hysteresis {result['energy_plastic']:.4e} J"
    )
    print(f"  energy residual    {result['energy_residual']:.3g} of the kinetic energy in")
    print(
        f"  small strain       {'NO' if 'strain' in result['invalid'] else 'yes'} "
        f"(h_max/R_eff = {result['max_overlap'] / float(params.r_eff):.3g}, limit {SMALL_STRAIN_LIMIT:g})"
    )
    print(
        f"  valid              {'yes' if result['valid'] else 'NO'}"
        + ("" if result["valid"] else f" ({', '.join(result['invalid'])})")
    )
    if args.plot is not None:
        print(f"  plot               {args.plot}")


# ----------------------------------------------------------------------------------------------
# jaxdem calibrate


def _add_calibrate(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit the damping factor alpha_d to a restitution coefficient",
        description="Find alpha_d such that an impact at --v0 has the target restitution "
        "(Newton's method on the derivative through the Gear integration, bracketed).",
    )
    p.add_argument(
        "--target-restitution",
        type=_float,
        required=True,
        metavar="E",
        help="target coefficient of restitution, in (0, 1)",
    )
    p.add_argument(
        "--v0",
        type=quantity("m/s"),
        default=1.0,
        metavar="V",
        help="impact velocity of the measurement (m/s, default 1)",
    )
    add_model_arguments(p)
    p.add_argument(
        "--alpha-d0",
        type=_float,
        default=0.3,
        metavar="A",
        help="starting value of alpha_d (default 0.3)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object, nothing else")
    p.set_defaults(run=_run_calibrate)


def _run_calibrate(args: argparse.Namespace) -> int:
    from ..studies import CALIBRATION_STEPS, calibrate_damping

    if args.alpha_d is not None:  # the flag every command shares; here it is the unknown
        raise UserError("--alpha-d is what calibrate finds; give its starting value as --alpha-d0")
    params = params_from_args(args)
    if not 0 < args.target_restitution < 1:
        raise UserError(f"--target-restitution must be in (0, 1), got {args.target_restitution:g}")
    model = contact_model(args)  # built once (`calibrate_damping` checks v0, once)
    options = model_options(args, CALIBRATION_STEPS, model=model)
    fit = calibrate_damping(
        args.target_restitution,
        params,
        args.v0,
        model,
        alpha_d0=args.alpha_d0,
        steps_per_contact=options["steps_per_contact"],
    )
    if not bool(fit.reachable):
        raise UserError(_unreachable_message(args, params, model, options, fit))
    result = {
        "alpha_d": json_number(fit.alpha_d),
        "restitution": json_number(fit.restitution),
        "target_restitution": args.target_restitution,
        "converged": bool(fit.converged),
        "iterations": int(fit.iterations),
        "loss": json_number(fit.loss),
    }
    if args.json:
        # (the parameters of the calibrated impact: the preset's alpha_d was not used)
        calibrated = params_dict(params._replace(alpha_d=float(fit.alpha_d)))
        print_json({**result, "v0": args.v0, **options, "params": calibrated})
        return 0 if result["converged"] else 1
    status = "converged" if result["converged"] else "NOT converged (target unreachable?)"
    print(
        f"alpha_d = {result['alpha_d']:.6f} gives e = {result['restitution']:.6f} "
        f"(target {args.target_restitution:g}) at v0 = {args.v0:g} m/s, {options['model']}: "
        f"{status}, {result['iterations']} iterations"
    )
    return 0 if result["converged"] else 1


def _unreachable_message(args: argparse.Namespace, params, model, options: dict, fit) -> str:
    """Why a calibration target is out of reach, and what would reach it (the largest e,
    at alpha_d = 0, of the elastic model, without adhesion, and at 10x and 0.1x v0)."""
    import numpy as np

    from ..studies import ALPHA_MAX, impact

    target, steps = args.target_restitution, options["steps_per_contact"]
    e_max, e_min = float(fit.restitution_max), float(fit.restitution_min)
    where = f"at v0 = {args.v0:g} m/s the {model.name} model gives e in [{e_min:.4g}, {e_max:.4g}]"
    where += f" for alpha_d in [0, {ALPHA_MAX:g}]"
    if target < e_min:
        return (
            f"--target-restitution {target:g} is not reachable: {where}; even alpha_d = "
            f"{ALPHA_MAX:g} leaves e = {e_min:.4g} (a lower target needs another model or v0)"
        )
    undamped = params._replace(alpha_d=0.0)
    alternatives = [
        ("without adhesion (--adhesion-force 0)", undamped._replace(adhesion_force=0.0), 1.0),
        (f"at --v0 {10 * args.v0:g}", undamped, 10.0),
        (f"at --v0 {args.v0 / 10:g}", undamped, 0.1),
    ]
    stacked = type(params)(
        *(np.array([getattr(q, n) for _, q, _ in alternatives]) for n in params._fields)
    )
    v0 = args.v0 * np.array([f for *_, f in alternatives])
    kw = dict(steps_per_contact=steps)
    e = np.asarray(impact(stacked, v0, model, **kw).restitution)
    tried = [(label, float(x)) for (label, _, _), x in zip(alternatives, e, strict=True)]
    if model.name == "elastic-plastic":
        e_el = float(impact(undamped, args.v0, "elastic", **kw).restitution)
        tried.insert(0, ("with --model elastic (no plastic loss)", e_el))
    losses = "plastic and adhesive" if model.name == "elastic-plastic" else "adhesive"
    reach = [f"{label} (e <= {x:.4g})" for label, x in tried if x >= target]
    miss = [f"{label} (e <= {x:.4g})" for label, x in tried if not x >= target]
    advice = f"it would reach {target:g} " + " or ".join(reach) if reach else ""
    if miss:
        advice += ("; not " if reach else f"it would not reach {target:g} ") + " nor ".join(miss)
    return (
        f"--target-restitution {target:g} is not reachable: {where}; the {losses} losses cap "
        f"e at {e_max:.4g} even without damping. Undamped, {advice}"
    )


def _add_materials(sub) -> None:
    p = sub.add_parser(
        "materials",
        help="list the built-in material presets and their sources",
        description="The built-in presets (jaxdem/io/materials/*.toml), each with its source; "
        "--json also gives every value (SI) and its source.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_run_materials)


def _run_materials(args: argparse.Namespace) -> int:
    from ..io import load_preset, preset_names

    presets = [load_preset(name) for name in preset_names()]
    if args.json:
        print_json(
            {
                m.name: {
                    "description": m.description,
                    "source": m.source,
                    "values": m.values,
                    "sources": m.sources,
                }
                for m in presets
            }
        )
        return 0
    for m in presets:
        print(f"{m.name}\n  {m.description}\n  source: {m.source}")
    print("use: --material NAME, or --material FILE.toml (format: docs/model.md §8)")
    return 0


# ----------------------------------------------------------------------------------------------

#: Subcommands: each adds its parser with `add(subparsers)` and sets `run`.
COMMANDS: list[Callable[[Any], None]] = [
    _add_impact,
    add_sweep,
    add_vcs,
    _add_calibrate,
    add_reproduce,
    add_compare,
    add_fit,
    _add_materials,
]


def build_parser() -> argparse.ArgumentParser:
    from .._version import __version__

    parser = _Parser(prog="jaxdem", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"jaxdem {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    import jax

    from .._runtime.configure import configure

    # The command line's process is its own: before any computation it asks for the caches and
    # XLA options a new process needs to start warm (`jaxdem.configure`, as the JAXDEM_*
    # variables say; a bad one is refused, exit status 2). Importing jaxdem sets none of them.
    try:
        configure()
    except ValueError as err:
        sys.stderr.write(f"jaxdem: error: {err}\n")
        return EXIT_USAGE
    # The command line reports SI numbers: compute them in float64 (the library itself keeps
    # JAX's default, float32, unless the user enables x64).
    jax.config.update("jax_enable_x64", True)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        sys.stderr.write(
            f"jaxdem {args.command}: interrupted; finished chunks are kept (FILE.partial/), "
            "rerun the same command to resume\n"
            if args.command in ("sweep", "vcs")
            else f"jaxdem {args.command}: interrupted\n"
        )
        return 130
    except (ValueError, TypeError, UserError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        sys.stderr.write(f"jaxdem {args.command}: error: {msg}\n")
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
