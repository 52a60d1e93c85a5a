"""The `jaxdem compare` subcommand: every contact law on one material, side by side (an edge:
imports the core, never the reverse).

`jaxdem compare --v0-range 0.05:20:24 --material ammonium-fluorescein-silicon [--json]
[--plot F.png]` prints one row per law (v_cs in the range, e at the lowest, middle and highest
v0, the small-strain flag) and draws e(v0) with the force-displacement loops.
"""

from __future__ import annotations

import argparse
import math


def add_compare(sub) -> None:
    """Register `jaxdem compare`."""
    from ._common import add_model_arguments, add_overwrite_argument, quantity, range_spec

    p = sub.add_parser(
        "compare",
        help="every contact law on one material: e(v0), v_cs, force-displacement loops",
        description=(
            "Compare Tomas' elastic and elastic-plastic models, JKR, DMT and Thornton-Ning on "
            "one material (docs/model.md §8): restitution over a velocity range, the critical "
            "sticking velocity in it, and the force-displacement loop of each law."
        ),
    )
    add_model_arguments(p, model_flags=False)  # every law with its defaults: no --model
    p.add_argument(
        "--v0-range",
        required=True,
        type=range_spec("m/s"),
        metavar="MIN:MAX:N",
        help="impact velocities (m/s), N log-spaced from MIN to MAX",
    )
    p.add_argument(
        "--models",
        default=None,
        metavar="A,B",
        help="laws to compare (default: elastic,elastic-plastic,jkr,dmt,thornton-ning)",
    )
    p.add_argument(
        "--v-loop", type=quantity("m/s"), default=None, metavar="V", help="loop velocity (m/s)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, metavar="F.png", help="draw the comparison here")
    add_overwrite_argument(p)
    p.set_defaults(run=_run_compare)


def _run_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from ..contact import model_names
    from ..studies import LAWS, compare_laws, comparison_table
    from ._common import UserError, check_plot, json_number, params_from_args, print_json

    params = params_from_args(args)
    v0 = np.asarray(args.v0_range, dtype=float)
    models = LAWS if args.models is None else tuple(m.strip() for m in args.models.split(","))
    unknown = [m for m in models if m not in model_names()]
    if unknown:
        raise UserError(f"--models: unknown law(s) {unknown}; choose from {model_names()}")
    check_plot(args.plot, args.overwrite)
    steps = {} if args.steps_per_contact is None else {"steps_per_contact": args.steps_per_contact}
    cmp = compare_laws(params, v0, models, v_loop=args.v_loop, **steps)
    rows = comparison_table(cmp)
    if args.plot is not None:
        from ..plot import plot_comparison
        from ._common import save_plot

        fig = plot_comparison(cmp, title=f"--material {args.material}")
        save_plot(fig, args.plot, args.overwrite)
    if args.json:
        laws = {
            name: {
                "v_cs": json_number(r.v_cs),
                "vcs_status": r.vcs_status,
                "restitution": [json_number(x) for x in r.restitution],
                "valid": [bool(x) for x in r.valid],
                "outcomes": row["outcomes"],
            }
            for (name, r), row in zip(cmp.laws.items(), rows, strict=True)
        }
        print_json(
            {
                "v0": [float(x) for x in cmp.v0],
                "tabor_parameter": cmp.tabor,
                "laws": laws,
                "skipped": cmp.skipped,
            }
        )
        return 0
    mid = cmp.v0[cmp.v0.size // 2]
    print(
        f"contact laws on --material {args.material}: Tabor parameter {cmp.tabor:.3g} "
        f"(JKR for >= 5, DMT for <= 0.1)"
    )
    print(
        f"{'law':16s} {'v_cs (m/s)':>12s} {f'e({cmp.v0[0]:.3g})':>10s} {f'e({mid:.3g})':>10s} "
        f"{f'e({cmp.v0[-1]:.3g})':>10s}  small strain"
    )
    for row in rows:
        v = row["v_cs"]
        vcs = f"{v:12.4g}" if math.isfinite(v) else f"{row['vcs_status']:>12s}"
        print(
            f"{row['law']:16s} {vcs} {row['e_low']:10.4f} {row['e_mid']:10.4f} "
            f"{row['e_high']:10.4f}  {'yes' if row['valid'] else 'NO'}"
        )
    for name, why in cmp.skipped.items():
        print(f"{name:16s} left out: {why}")
    if args.plot is not None:
        print(f"plot: {args.plot}")
    return 0
