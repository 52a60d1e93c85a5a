"""The `jaxdem reproduce` subcommand (an edge: imports the core, never the reverse).

`jaxdem reproduce --out DIR` regenerates every result of the paper (Figs. 2–5, the restitution
table, the Gear-against-diffrax agreement) as PNG files and `DIR/REPORT.md`;
`jaxdem reproduce --benchmark chung-ooi --out DIR` runs the Chung & Ooi (2011) benchmark suite
instead (tests 1–8: figures, `chung_ooi_results.csv` and `DIR/REPORT.md`). `--smoke` runs tiny
grids (CI). The output folder is jaxdem's own (its marker): an existing one is refused without
`--overwrite`, one jaxdem did not write always. Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse

from ._common import add_overwrite_argument

#: `--benchmark`: the report each one writes.
BENCHMARKS = {
    "paper": "Jasevicius, Kacianauskas & Tomas (2009), the paper jaxdem reproduces (default)",
    "chung-ooi": "Chung & Ooi (2011), the DEM benchmark suite at particle impact level, tests 1-8",
}


def add_reproduce(sub) -> None:
    """Register `jaxdem reproduce`."""
    p = sub.add_parser(
        "reproduce",
        help="regenerate the paper's figures and tables (or a benchmark suite) into a report",
        description=(
            "Regenerate every result of Jasevicius, Kacianauskas & Tomas (2009): Figs. 2-4 "
            "(impacts at R_eff = 0.3 um), Fig. 5 (critical sticking velocity), the restitution "
            "table and the Gear-against-diffrax agreement, as PNG files and DIR/REPORT.md. "
            "With --benchmark chung-ooi: the Chung & Ooi (2011) suite's tests 1-8 instead, "
            "each test's figure beside its Hertz or rigid-body closed form and a table saying "
            "where jaxdem agrees and where and why it differs."
        ),
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument(
        "--benchmark",
        choices=tuple(BENCHMARKS),
        default="paper",
        help="which report: " + "; ".join(f"{k}: {v}" for k, v in BENCHMARKS.items()),
    )
    p.add_argument(
        "--solver",
        choices=["diffrax", "gear"],
        default=None,
        help="--benchmark chung-ooi: the oblique solve's integrator, diffrax (default) or "
        "Gear's scheme (400 steps per contact time)",
    )
    p.add_argument("--smoke", action="store_true", help="tiny grids, under a minute (CI)")
    add_overwrite_argument(p)
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar or lines (they go to stderr)"
    )
    p.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    import contextlib
    import pathlib

    from ..io import OutputError, claim_folder
    from ..paper import chung_ooi_report, reproduce
    from ._common import UserError, claim_outputs

    if args.solver is not None and args.benchmark != "chung-ooi":
        raise UserError(
            "--solver is taken by --benchmark chung-ooi only: the paper's report runs both "
            "solvers (its Gear-against-diffrax section)"
        )
    out = pathlib.Path(args.out)
    with contextlib.ExitStack() as stack:
        # A folder of jaxdem's own (its marker), new or empty: never one it did not write.
        claim_outputs(args.command, [("--out", args.out)], args.overwrite, stack, folder=True)
        try:
            claim_folder(out, "report folder")
        except OutputError as err:
            raise UserError(str(err)) from None
        if args.benchmark == "chung-ooi":
            results = chung_ooi_report(
                out, smoke=args.smoke, progress=not args.no_progress,
                solver=args.solver or "diffrax",
            )  # fmt: skip
        else:
            results = reproduce(out, smoke=args.smoke, progress=not args.no_progress)
    t = results["timings"]["total"]
    load0, load1 = results["load"]
    print(f"report   {results['report']}")
    print(f"figures  {', '.join(sorted(p.name for p in out.glob('*.png')))}")
    print(f"wall     {t:.1f} s (load average {load0:.2f} -> {load1:.2f})")
    return 0
