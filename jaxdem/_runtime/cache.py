r"""Compile once per machine: JAX's persistent compilation cache, on request.

A jaxdem solve compiles for seconds (the Gear loop with event landing is a large XLA program)
and runs for milliseconds, so every new process — each `jaxdem impact`, each notebook kernel —
would pay the compilation again. `jaxdem.configure()` (which the command line calls) points
JAX's own persistent compilation cache (`jax_compilation_cache_dir`) at a folder in the user's
cache directory, so a program compiled once is read from disk by every later process on this
machine. Importing jaxdem does not: the cache is JAX's setting for the whole process (every
program of the process is cached there), so it is the user's to ask for.

- **Where:** `configure(cache_dir=PATH)`, else `$JAXDEM_CACHE_DIR`, else
  `$XDG_CACHE_HOME/jaxdem/xla`, else `~/.cache/jaxdem/xla`.
- **Off:** `configure(cache_dir=False)`, or `JAXDEM_COMPILATION_CACHE=off`.
- **Yours wins:** if JAX already has a cache folder (`JAX_COMPILATION_CACHE_DIR`, or
  `jax.config.update("jax_compilation_cache_dir", ...)`), jaxdem keeps it unless given a folder.

JAX caches only XLA's compilation; tracing and lowering would still run in every process. For
jaxdem's large kernels `jaxdem._runtime.traces` keeps the traced programs too, in a
`jaxdem-traces` folder inside this one.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
import warnings

from . import config

#: Programs that compile faster than this (s) are not written to the cache.
MIN_COMPILE_SECONDS = 0.5

_DIR, _MIN_TIME = "jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs"


def default_cache_dir() -> pathlib.Path:
    """`$JAXDEM_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxdem/xla`, else `~/.cache/jaxdem/xla`."""
    mine = config.cache_dir()
    if mine is not None:
        return mine
    base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    return pathlib.Path(base).expanduser() / "jaxdem" / "xla"


def set_compilation_cache(path: str | os.PathLike | None) -> str | None:
    """Use JAX's persistent compilation cache in `path` (None: `default_cache_dir()`, or the
    folder JAX already has, which is kept). Returns the folder in use, as JAX has it, or None
    when the default folder cannot be created (a `RuntimeWarning`; a `path` given that cannot
    is refused)."""
    import jax

    current = jax.config.jax_compilation_cache_dir
    applied = config.APPLIED
    if path is None and current:
        return current
    folder = pathlib.Path(path).expanduser() if path is not None else default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        if path is not None:
            raise ValueError(f"cache_dir: cannot create {str(folder)!r}: {error}") from None
        warnings.warn(f"jaxdem: no compilation cache ({error})", RuntimeWarning, stacklevel=3)
        return None
    if applied.jax_before is None:
        applied.jax_before = (current, getattr(jax.config, _MIN_TIME))
    _point_jax_at(str(folder), MIN_COMPILE_SECONDS)
    applied.cache_dir = folder
    return str(folder)


def unset_compilation_cache() -> None:
    """Give JAX back the two settings it had before jaxdem set its cache folder (a folder of
    the user's is left as it is)."""
    import jax

    applied = config.APPLIED
    if applied.jax_before is not None:
        before_dir, before_time = applied.jax_before
        if jax.config.jax_compilation_cache_dir == str(applied.cache_dir):
            _point_jax_at(before_dir, before_time)
    applied.cache_dir = applied.jax_before = None


def _point_jax_at(folder: str | None, min_compile_seconds: float) -> None:
    """Set JAX's cache folder and minimum compile time. JAX opens its cache once, at the first
    compilation with a folder set, and keeps that one: where the folder changes, its cache is
    reset (`reset_cache`) so that the next compilation opens the new one (or none)."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    changed = jax.config.jax_compilation_cache_dir != folder
    jax.config.update(_DIR, folder)
    jax.config.update(_MIN_TIME, min_compile_seconds)
    if changed:
        compilation_cache.reset_cache()


def write_atomic(path: str | os.PathLike, data: bytes | bytearray) -> None:
    """Write `data` to `path` through a temporary file of its own in the same folder, synced,
    then renamed over `path`: a reader never sees half a file (a killed process leaves the old
    file or none), and two writers never share a temporary name. Used for checkpoints
    (`jaxdem._runtime.threads`) and traced programs (`jaxdem._runtime.traces`)."""
    path = pathlib.Path(path)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as f:
            f.write(bytes(data))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise
