"""What `jaxdem sweep` and `jaxdem vcs` share: the range flags of a grid and the flags of a
chunked run, the grid's axes from them, the output formats, and the checkpoint folder a run
keeps its finished chunks in (an edge module: it imports the core lazily).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .._params import UNITS
from ._common import UserError, add_overwrite_argument, range_spec

_RANGE_HELP = (
    "A:B:N (N log-spaced values), A:B:N:lin (linear), or a list x1,x2,...; "
    "write --flag=SPEC when SPEC starts with '-'"
)


def _add_range_arguments(parser: argparse.ArgumentParser, names: tuple[str, ...]) -> None:
    for name in names:
        unit = UNITS.get(name, "m/s")
        parser.add_argument(
            f"--{name.replace('_', '-')}-range",
            type=range_spec(unit),
            default=None,
            metavar="SPEC",
            help=f"grid of {name} ({unit}): {_RANGE_HELP}",
        )


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--adhesion-scaling",
        choices=["fixed", "proportional"],
        default=None,
        help="F_h0 the same for every radius (fixed, the paper's, the default) or "
        "F_h0 * R_eff / 0.3 um",
    )
    parser.add_argument(
        "--chunk-size", type=int, default=None, metavar="N", help="impacts per compiled call"
    )
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it goes to stderr)"
    )
    add_overwrite_argument(parser)


#: The parameters that `--restitution` needs one value of: alpha_d is what it sets, and its
#: inverse is the non-adhesive Hertz-Tsuji law's, checked on one adhesion.
_ONE_WITH_RESTITUTION = {
    "alpha_d": "--restitution sets alpha_d",
    **{
        name: "--restitution's inverse is the non-adhesive Hertz-Tsuji law's, checked on one "
        f"--{name.replace('_', '-')}"
        for name in ("adhesion_force", "surface_energy")
    },
}


def _axes(args: argparse.Namespace, names: tuple[str, ...]) -> dict[str, Any]:
    """The grid axes: a range flag wins over the scalar flag (giving both is an error, and so
    is a range of a parameter that `--restitution` needs one value of)."""
    axes = {}
    for name in names:
        values = getattr(args, f"{name}_range")
        if values is None:
            continue
        flag = name.replace("_", "-")
        if getattr(args, name, None) is not None:
            raise UserError(f"give --{flag} or --{flag}-range, not both")
        if getattr(args, "restitution", None) is not None and name in _ONE_WITH_RESTITUTION:
            raise UserError(
                f"give --restitution or --{flag}-range, not both ({_ONE_WITH_RESTITUTION[name]})"
            )
        axes[name] = values
    return axes


def adhesion_scaling(args: argparse.Namespace, model, params) -> str:
    """`--adhesion-scaling` (default "fixed"); "proportional" refused for a law that does not
    read F_h0 (`jaxdem.studies.law_parameters`), where it would change nothing."""
    from ..studies import law_parameters

    scaling = args.adhesion_scaling or "fixed"
    if scaling == "proportional" and "adhesion_force" not in law_parameters(model, params):
        raise UserError(
            f"--adhesion-scaling proportional scales F_h0 (adhesion_force), which the "
            f"{model.name} law does not use; it reads {', '.join(law_parameters(model, params))}"
        )
    return scaling


def checkpoint_folder(out: str) -> str:
    """Where a run writing `out` keeps its finished chunks until it is done: `out.partial/`."""
    return out + ".partial"


def _remove_checkpoint(command: str, folder: str) -> None:
    """Remove the run's checkpoint folder (only the files jaxdem wrote; a note if others are
    left there)."""
    from ..io import remove_checkpoint

    left = remove_checkpoint(folder)
    if left:
        sys.stderr.write(
            f"jaxdem {command}: note: {folder!r} kept: it holds files jaxdem did not write "
            f"({', '.join(left[:5])})\n"
        )


def _extension_is(path: str, suffixes) -> bool:
    """Whether `path` ends in one of `suffixes` (case and a trailing slash ignored)."""
    return path.lower().rstrip("/").endswith(suffixes)


#: The file formats of `jaxdem sweep --out` and `jaxdem vcs --out`.
SWEEP_FORMATS = (".csv", ".npz", ".json", ".nc", ".zarr")


def _check_chunk(args: argparse.Namespace) -> None:
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UserError(f"--chunk-size must be >= 1, got {args.chunk_size}")
