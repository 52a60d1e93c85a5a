r"""Every `JAXDEM_*` environment variable, read and validated here, and nowhere else.

Importing jaxdem reads none of them and changes nothing of the process. They are the defaults
of `jaxdem.configure` (which the command line calls in its entry point) and, for the host
threads alone, of every large batch:

- `JAXDEM_COMPILATION_CACHE` (on / off): JAX's persistent compilation cache (default on);
- `JAXDEM_CACHE_DIR` (a folder): its folder (default `$XDG_CACHE_HOME/jaxdem/xla`, else
  `~/.cache/jaxdem/xla`);
- `JAXDEM_TRACE_CACHE` (on / off): the traced programs kept on disk inside it (default on);
- `JAXDEM_XLA_LOOPS` (on / off / a number of bytes): XLA:CPU's small-loop kernels and their
  threshold (default on, `jaxdem._runtime.xla.LOOP_THRESHOLD`);
- `JAXDEM_XLA_EMITTERS` (`fusion` / `elemental`): XLA:CPU's kernel emitters (default `fusion`,
  XLA's own);
- `JAXDEM_THREADS` (a whole number >= 1): the most host threads a large CPU batch is split
  over (default: one per core).

"on" is any of `1, on, true, yes`, "off" any of `0, off, false, no` (any case); an empty
variable is an unset one. Any other value is refused with a `ValueError` that names the
variable, whenever it is read (as equinox's `_config.py` does for `EQX_ON_ERROR`).

The variables are read when they are used, not once at import: a program (or a test) that
sets one before the call that uses it is heard. What `jaxdem.configure` applied is recorded
in `APPLIED`, jaxdem's own record; `jaxdem.configuration()` reads it.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib

#: The spellings of "on" and "off" of a switch.
ON = frozenset({"1", "on", "true", "yes"})
OFF = frozenset({"0", "off", "false", "no"})

#: The emitters `JAXDEM_XLA_EMITTERS` (and `configure(xla_emitters=...)`) may name: XLA:CPU's
#: fusion emitters (its default: jaxdem sets nothing) or its elemental emitters.
EMITTERS = ("fusion", "elemental")


def _value(name: str) -> str:
    return os.environ.get(name, "").strip()


def _switch(name: str) -> bool | None:
    """A switch: True (on), False (off) or None (unset)."""
    value = _value(name).lower()
    if not value:
        return None
    if value in ON:
        return True
    if value in OFF:
        return False
    raise ValueError(f"{name} must be on or off (1/0, on/off, true/false, yes/no), got {value!r}")


def compilation_cache() -> bool | None:
    """`JAXDEM_COMPILATION_CACHE`: JAX's persistent compilation cache on or off (None: unset)."""
    return _switch("JAXDEM_COMPILATION_CACHE")


def cache_dir() -> pathlib.Path | None:
    """`JAXDEM_CACHE_DIR`: the compilation cache's folder (None: unset). A path naming something
    that is not a folder is refused."""
    value = _value("JAXDEM_CACHE_DIR")
    if not value:
        return None
    path = pathlib.Path(value).expanduser()
    if path.exists() and not path.is_dir():
        raise ValueError(f"JAXDEM_CACHE_DIR must name a folder, got {value!r} (not a folder)")
    return path


def trace_cache() -> bool | None:
    """`JAXDEM_TRACE_CACHE`: the traced programs kept on disk, on or off (None: unset)."""
    return _switch("JAXDEM_TRACE_CACHE")


def xla_loops() -> bool | int | None:
    """`JAXDEM_XLA_LOOPS`: XLA's small-loop kernels on (True), off (False), on with a threshold
    of this many bytes (an int >= 0), or None (unset)."""
    value = _value("JAXDEM_XLA_LOOPS").lower()
    if not value:
        return None
    if value in ON | OFF:
        return value in ON
    try:
        threshold = int(value)
    except ValueError:
        raise ValueError(
            f"JAXDEM_XLA_LOOPS must be on, off or a number of bytes, got {value!r}"
        ) from None
    if threshold < 0:
        raise ValueError(f"JAXDEM_XLA_LOOPS must be >= 0 bytes, got {threshold}")
    return threshold


def xla_emitters() -> str | None:
    """`JAXDEM_XLA_EMITTERS`: `"fusion"` or `"elemental"` (None: unset)."""
    value = _value("JAXDEM_XLA_EMITTERS").lower()
    if not value:
        return None
    if value not in EMITTERS:
        raise ValueError(f"JAXDEM_XLA_EMITTERS must be fusion or elemental, got {value!r}")
    return value


def threads_variable() -> int | None:
    """`JAXDEM_THREADS`: the most host threads a batch is split over (None: unset)."""
    value = _value("JAXDEM_THREADS")
    if not value:
        return None
    try:
        threads = int(value)
    except ValueError:
        threads = 0
    if threads < 1:
        raise ValueError(f"JAXDEM_THREADS must be a whole number >= 1, got {value!r}")
    return threads


def check_environment() -> None:
    """Read every `JAXDEM_*` variable once: a bad value is refused now, naming it."""
    for read in (compilation_cache, cache_dir, trace_cache, xla_loops, xla_emitters):
        read()
    threads_variable()


@dataclasses.dataclass
class Applied:
    """What `jaxdem.configure` has applied in this process (nothing until it is called)."""

    #: The compilation-cache folder jaxdem gave JAX, and JAX's two settings before it did (to
    #: restore them on `configure(cache_dir=False)`).
    cache_dir: pathlib.Path | None = None
    jax_before: tuple | None = None
    #: The folder of the traced programs (None: they are traced in every process).
    trace_folder: pathlib.Path | None = None
    #: The flags jaxdem added to `XLA_FLAGS` (the rest are the user's).
    xla_flags: tuple[str, ...] = ()
    #: The most host threads, as configured (None: `JAXDEM_THREADS`, else one per core).
    threads: int | None = None
    #: The arguments `configure` was given (and could apply), which later calls keep.
    given: dict = dataclasses.field(default_factory=dict)


#: jaxdem's record of what `configure` applied.
APPLIED = Applied()


def threads() -> int | None:
    """The most host threads a large batch may be split over: `configure(threads=...)`, else
    `JAXDEM_THREADS`, else None (one per core, `jaxdem._runtime.threads.cpu_cores`)."""
    return APPLIED.threads if APPLIED.threads is not None else threads_variable()
