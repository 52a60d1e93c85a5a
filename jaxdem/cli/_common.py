"""What the `jaxdem` subcommands share: the parser, the parameter and model flags, JSON output.

An edge module: it imports the core lazily, and no subcommand module imports another.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from typing import Any

from .._params import PARAM_NAMES, UNITS

EXIT_USAGE = 2

#: The contact model of a normal impact when `--model` is not given.
DEFAULT_MODEL = "elastic-plastic"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) that reads `-2.64e-9` as a number."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


class UserError(Exception):
    """A bad input: printed as one line, exit status 2."""


# ----------------------------------------------------------------------------------------------
# Shared parameter flags.

_FLAGS = {
    "youngs_modulus": "Young's modulus E",
    "poisson_ratio": "Poisson ratio nu",
    "density": "density rho",
    "r_eff": "effective radius R_eff = R1 R2/(R1+R2)",
    "mass_factor": "m_eff / (4/3 pi rho R_eff^3): 4 equal spheres, 1 sphere on a wall",
    "adhesion_force": "adhesion force F_h0 (<= 0)",
    "separation": "separation range |a_F0| (> 0)",
    "yield_strength": "micro-yield strength p_f",
    "kappa_p": "plastic repulsion coefficient kappa_p",
    "kappa_a": "elastic-plastic area coefficient kappa_A",
    "alpha_d": "Tsuji damping factor alpha_d",
    "surface_energy": "work of adhesion w of JKR, DMT, Thornton-Ning (LAMMPS' cohesion is w/2)",
    "target_youngs_modulus": "Young's modulus E2 of the target (default: the particle's; inf: a "
    "rigid target, taken by the oblique impact only so far)",
    "target_poisson_ratio": "Poisson ratio nu2 of the target (default: the particle's)",
}


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None


def check_plot(path: str | None, overwrite: bool = False) -> None:
    """Refuse a `--plot` file that is not a PNG, or that cannot be written (`check_output`),
    before any work is done."""
    if path is not None:
        if not path.lower().endswith(".png"):
            raise UserError(f"--plot must name a .png file, got {path!r}")
        check_output(path, "--plot", overwrite)


# ----------------------------------------------------------------------------------------------
# Outputs: checked before any work, never lost (README, "Nothing is lost").


def add_overwrite_argument(parser: argparse.ArgumentParser) -> None:
    """`--overwrite`: replace an existing output (else it is refused, before any work)."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output file, or a Zarr store or folder jaxdem wrote (never a "
        "folder it did not write); without it an existing output is refused before any work",
    )


def _parent_problem(path: str) -> str | None:
    """Why files cannot be made at `path` (its folder missing, a file, not writable), or None."""
    import os

    parent = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(parent):
        if not os.access(parent, os.W_OK | os.X_OK):
            return f"the folder {parent!r} is not writable"
        return None
    above = parent
    while not os.path.exists(above) and os.path.dirname(above) != above:
        above = os.path.dirname(above)
    if os.path.exists(above) and not os.path.isdir(above):
        return f"{above!r} is a file, not a folder"
    return f"the folder {parent!r} does not exist"


def check_output(path: str, flag: str, overwrite: bool, folder: bool = False) -> None:
    """Refuse (`UserError`, before any work) an output `path` that cannot be written: its
    folder missing or not writable, under a file, a folder where a file belongs (or a file
    where a folder belongs, `folder=True`: a Zarr store or a report folder), a folder jaxdem
    did not write (never touched, even with `--overwrite`), or an existing output without
    `--overwrite`. A checkpoint folder `PATH.partial/` there must be jaxdem's too."""
    import os

    from ..io import OWNER_MARKER, is_owned

    where = f"{flag} {path!r}"
    problem = _parent_problem(path.rstrip("/") or path)
    if problem:
        raise UserError(f"{where}: {problem}")
    target = os.path.normpath(path)
    if folder:
        if os.path.exists(target) and not os.path.isdir(target):
            raise UserError(f"{where} is a file, not a folder")
        if os.path.isdir(target) and any(os.scandir(target)):
            if not is_owned(target):
                raise UserError(
                    f"{where} is a folder jaxdem did not write (it has no {OWNER_MARKER} marker): "
                    "jaxdem never writes into or deletes it, even with --overwrite; choose "
                    "another"
                )
            if not overwrite and not os.path.isdir(target + ".partial"):
                raise UserError(f"{where} exists; give --overwrite to replace it")
    else:
        if os.path.isdir(target):
            raise UserError(f"{where} is a folder, not a file")
        if path.endswith("/"):
            raise UserError(f"{where} ends in '/', as a folder; it must name a file")
        if os.path.exists(target) and not overwrite:
            raise UserError(f"{where} exists; give --overwrite to replace it")
    partial = target + ".partial"
    if os.path.lexists(partial):
        if not os.path.isdir(partial):
            raise UserError(f"{where}: its checkpoint {partial!r} is a file, not a folder")
        if any(os.scandir(partial)) and not is_owned(partial):
            raise UserError(
                f"{where}: its checkpoint folder {partial!r} exists and was not written by "
                f"jaxdem (it has no {OWNER_MARKER} marker); jaxdem never writes into or deletes "
                "it: move it away or choose another output"
            )


def lock_outputs(command: str, paths, stack) -> None:
    """Hold a lock on every output in `paths` for the rest of the run (`stack`, a
    `contextlib.ExitStack`): a second run writing one of them is refused at once, naming the
    first (`jaxdem.io._files.OutputLock`); a lock left by a run that died is taken over, with a
    note on stderr."""
    from ..io import OutputError, OutputLock

    for path in paths:
        try:
            lock = stack.enter_context(OutputLock(path))
        except OutputError as err:
            raise UserError(str(err)) from None
        if lock.stale is not None:
            who = lock.stale
            sys.stderr.write(
                f"jaxdem {command}: note: taking over the lock {str(lock.path)!r} of pid "
                f"{who.get('pid', '?')} (started {who.get('time', '?')}), which is no longer "
                "running\n"
            )


def claim_outputs(command: str, outputs, overwrite: bool, stack, folder: bool = False) -> None:
    """`check_output` every `(flag, path)` of `outputs`, lock them (`lock_outputs`), and check
    them again under the lock (another run may have written one meanwhile)."""
    for flag, path in outputs:
        check_output(path, flag, overwrite, folder)
    lock_outputs(command, [path for _, path in outputs], stack)
    for flag, path in outputs:
        check_output(path, flag, overwrite, folder)


def save_plot(fig, path: str, overwrite: bool = False) -> None:
    """Save the matplotlib figure `fig` to the `--plot` file `path`: written beside it and
    renamed over it (`jaxdem._runtime.threads.atomic_output`), so a failed write leaves no half file
    and an existing one whole; an `OSError` is one line naming it (`writing`)."""
    from ..io import atomic_output
    from ..plot import save_figure

    with writing("--plot", path), atomic_output(path, overwrite) as tmp:
        save_figure(fig, tmp)


class writing:
    """A context manager that turns an `OSError` while writing `path` (a full disk, a folder
    made read-only meanwhile) into a one-line `UserError` naming it."""

    def __init__(self, flag: str, path: str) -> None:
        self.flag, self.path = flag, path

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, err, tb) -> bool:
        if isinstance(err, OSError):
            reason = err.strerror or type(err).__name__
            raise UserError(f"{self.flag} {self.path!r}: cannot write it: {reason}") from None
        return False


def quantity(unit: str, allow_inf: bool = False):
    """An argparse type: a number (SI) or a quantity with a unit, e.g. `"2 m/min"`, converted
    to `unit` by pint (`jaxdem.io._units`); a wrong dimension is refused naming both units.
    `allow_inf`: `inf` is also read (a rigid target's Young's modulus)."""

    def parse(text: str) -> float:
        from ..io import to_si

        if allow_inf and text.strip().lower() in ("inf", "+inf", "infinity"):
            return math.inf
        try:
            return to_si(text, unit)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    parse.__name__ = f"quantity in {unit}"
    return parse


def range_spec(unit: str):
    """An argparse type for a grid spec (`jaxdem.grid`'s `A:B:N[:lin]` or `x1,x2,...`) whose
    values may carry units, e.g. `"1 mm/s:10 m/s:32"`."""

    def parse(text: str):
        from ..io import parse_axis, to_si

        try:  # a range A:B:N is made later, once the grid's size is checked
            return parse_axis(text, number=lambda x: to_si(x, unit))
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    parse.__name__ = f"range in {unit}"
    return parse


def add_model_arguments(
    parser: argparse.ArgumentParser, model_flags: bool = True, oblique: bool = False
) -> None:
    """The material, parameter and model flags shared by the subcommands (SI units); without
    `model_flags`, no `--model` and no model options (a command that takes every law with its
    defaults, `compare`, then refuses them instead of ignoring them). `oblique`: the command
    also runs oblique impacts, whose default law is `elastic` (`--model` then defaults to
    None, read as elastic-plastic for a normal impact by `contact_model`)."""
    parser.add_argument(
        "--material",
        default="limestone",
        metavar="NAME|FILE.toml",
        help="a preset (limestone, ammonium-fluorescein-silicon, psl-quartz; `jaxdem materials` "
        "lists them) or a material file; every parameter flag overrides it",
    )
    for name in PARAM_NAMES:
        parser.add_argument(
            f"--{name.replace('_', '-')}",
            type=quantity(UNITS[name], allow_inf=name == "target_youngs_modulus"),
            default=None,
            metavar="X",
            help=f"{_FLAGS[name]} ({UNITS[name]})",
        )
    from ..studies import (
        CALIBRATION_STEPS,
        COMPARE_STEPS_PER_CONTACT,
        DEFAULT_STEPS_PER_CONTACT,
        VCS_STEPS_PER_CONTACT,
    )

    if model_flags:
        _add_model_flags(parser, oblique)
    parser.add_argument(
        "--steps-per-contact",
        type=int,
        default=None,
        metavar="N",
        help="Gear steps per Hertz contact time (default: the library's for the command: "
        f"{DEFAULT_STEPS_PER_CONTACT} for impact and sweep, {COMPARE_STEPS_PER_CONTACT} for "
        f"compare, {CALIBRATION_STEPS} for calibrate and fit, {VCS_STEPS_PER_CONTACT} for vcs)",
    )


def _add_model_flags(parser: argparse.ArgumentParser, oblique: bool = False) -> None:
    from ..contact import model_names

    parser.add_argument(
        "--model",
        choices=list(model_names()),
        default=None if oblique else DEFAULT_MODEL,
        help=f"contact model (default {DEFAULT_MODEL}"
        + ("; elastic for an oblique impact, without adhesion)" if oblique else ")"),
    )
    parser.add_argument(
        "--yield-law",
        choices=["continuous", "printed"],
        default=None,
        help="Tomas' law: force beyond yield, continuous (default) or eq. 13 as printed",
    )
    parser.add_argument(
        "--damping-overlap",
        choices=["elastic", "total"],
        default=None,
        help="Tomas' law: damping on the elastic overlap (default) or on h (eq. 7 printed)",
    )
    parser.add_argument(
        "--detachment",
        choices=["displacement", "force"],
        default=None,
        help="JKR: break at the instability -0.75 S (default) or at the pull-off force (LAMMPS)",
    )
    parser.add_argument(
        "--vdw-tail",
        action="store_const",
        const=True,
        default=None,
        help="DMT: the van der Waals attraction outside contact (z0 = --separation)",
    )


def params_from_args(args: argparse.Namespace, rigid_target: bool = False):
    """The `Params` of the preset with every flag given on the command line overriding it.

    `--target-youngs-modulus inf` (a rigid target) is refused unless `rigid_target` (the
    oblique impact, which takes it beside the `Params`: these keep the preset's target then)."""
    from ..io import load_material

    overrides = {n: getattr(args, n) for n in PARAM_NAMES if getattr(args, n, None) is not None}
    if math.isinf(overrides.get("target_youngs_modulus", 0.0)):
        if not rigid_target:
            raise UserError(
                "--target-youngs-modulus inf (a rigid target) is taken by the oblique impact "
                "only so far (--angle, --friction); the normal contact laws need a finite E2"
            )
        del overrides["target_youngs_modulus"]
    return load_material(getattr(args, "material", "limestone"), **overrides)


def contact_model(args: argparse.Namespace):
    """The `ContactModel` the model flags name (its options checked: one line if wrong), and
    no material flag or range (`--kappa-p`, `--yield-strength-range`) of a parameter it does
    not read (`ContactModel.reads`): it would change nothing."""
    model = _model_of_flags(args)
    reads = model.reads()
    if reads is not None:
        unread = [
            f"--{n.replace('_', '-')}{suffix}"
            for n in PARAM_NAMES
            if n not in reads
            for suffix in ("", "-range")
            if getattr(args, n + suffix.replace("-", "_"), None) is not None
        ]
        if unread:
            read = ", ".join(n for n in PARAM_NAMES if n in reads)
            raise UserError(
                f"{' '.join(unread)}: the {model.name} law does not read "
                f"{'this parameter' if len(unread) == 1 else 'these parameters'}, so "
                f"{'it' if len(unread) == 1 else 'they'} would change nothing (it reads {read})"
            )
    return model


def _model_of_flags(args: argparse.Namespace):
    from ..contact import make_model

    options = dict(
        yield_law=args.yield_law,
        damping_overlap=args.damping_overlap,
        detachment=getattr(args, "detachment", None),
        tail=getattr(args, "vdw_tail", None),
    )
    try:
        return make_model(args.model or DEFAULT_MODEL, **options)
    except ValueError as err:
        flag = {"tail": "vdw-tail"}
        flags = [
            f"--{flag.get(k, k).replace('_', '-')}" for k, v in options.items() if v is not None
        ]
        raise UserError(f"{err} ({' '.join(flags)} given)" if flags else str(err)) from None


def model_options(
    args: argparse.Namespace, default_steps: int | None = None, model: Any = None
) -> dict[str, Any]:
    """The settings the model flags set, as a command reports them: the model's name, its
    options with their values (e.g. Tomas' `yield_law`, `damping_overlap`) and the steps
    (`--steps-per-contact`, else `default_steps`: the default of the library function the
    command calls, `jaxdem.DEFAULT_STEPS_PER_CONTACT` unless given). `model`: the
    `ContactModel` the command built from the flags (`contact_model`), else built here."""
    from ..studies import DEFAULT_STEPS_PER_CONTACT

    model = contact_model(args) if model is None else model
    default = DEFAULT_STEPS_PER_CONTACT if default_steps is None else default_steps
    steps = args.steps_per_contact if args.steps_per_contact is not None else default
    return dict(model=model.name, **model.options(), steps_per_contact=steps)


def params_dict(params) -> dict[str, float]:
    return {n: float(getattr(params, n)) for n in PARAM_NAMES}


def json_number(x: Any) -> Any:
    """JSON has no NaN or inf: they become null."""
    if isinstance(x, bool):
        return x
    x = float(x)
    return x if math.isfinite(x) else None


def print_json(obj: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")


def warn_invalid(
    command: str, n_invalid: int, n_total: int, worst_ratio: float, reasons: tuple = ()
) -> None:
    """One line on stderr when impacts are marked `valid = false` (`jaxdem.Invalid`): outside
    the small-strain limit or the law's own assumptions (`ContactModel.in_range`), an energy
    balance that does not close, an ill-conditioned restitution, undecided. The results are
    still written; they are marked."""
    from ..contact import SMALL_STRAIN_LIMIT

    what = "the impact is" if n_total == 1 else f"{n_invalid} of {n_total} impacts are"
    detail = ", ".join(_REASON_TEXT.get(r, r) for r in reasons) or (
        "outside the contact law's range of validity, docs/model.md §8"
    )
    if worst_ratio > SMALL_STRAIN_LIMIT:
        detail += f"; h_max/R_eff up to {worst_ratio:.3g} > {SMALL_STRAIN_LIMIT:g}"
    sys.stderr.write(
        f"jaxdem {command}: warning: {what} not to be trusted ({detail}); results are marked "
        "valid = false (docs/model.md §3)\n"
    )


#: `jaxdem.Invalid` reasons as the warnings word them.
_REASON_TEXT = {
    "strain": "outside the small-strain limit",
    "law_range": "outside the law's own assumptions, docs/model.md §8",
    "energy": "the energy balance does not close (energy_residual)",
    "conditioning": "the attraction amplifies the integration error into e, docs/model.md §4",
    "undecided": "undecided within max_steps",
    "unconverged": "the oblique solve did not converge (a phase missed its event or its budget)",
    "input": "an input out of range",
}


def tabor_note(model, params) -> str:
    """A note when Tabor's parameter is outside the range where `model`'s law holds, else ''."""
    from .._params import Params, tabor_parameter

    lo, hi = model.tabor_range
    # On host floats (`params_dict`): the formula is plain arithmetic, and on 0-d JAX arrays
    # its operations would load eight compiled programs (~25 ms each on a warm CLI run).
    mu = float(tabor_parameter(Params(**params_dict(params))))
    if lo <= mu <= hi:
        return ""
    side = f"below {lo:g}" if mu < lo else f"above {hi:g}"
    other = "DMT (--model dmt)" if mu < lo else "JKR (--model jkr)"
    return (
        f"Tabor's parameter is {mu:.3g}, {side}: the {model.name} law holds for "
        f"{lo:g} <= mu <= {hi:g} (Johnson & Greenwood 1997); {other} is nearer this contact"
    )
