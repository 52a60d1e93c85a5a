r"""Compile once per machine: JAX's persistent compilation cache, on by default.

A jaxdem solve compiles for seconds (the Gear loop with event landing is a large XLA program)
and runs for milliseconds, so every new process — each `jaxdem impact`, each notebook kernel —
used to pay the compilation again. On import jaxdem points JAX's own persistent compilation
cache (`jax_compilation_cache_dir`) at a folder in the user's cache directory, so a program
compiled once is read from disk by every later process on this machine.

- **Where:** `$JAXDEM_CACHE_DIR` if set, else `$XDG_CACHE_HOME/jaxdem/xla`, else
  `~/.cache/jaxdem/xla`.
- **Off:** set `JAXDEM_COMPILATION_CACHE=off` (or `0`, `false`, `no`) before importing jaxdem.
- **Yours wins:** if JAX already has a cache folder (`JAX_COMPILATION_CACHE_DIR`, or
  `jax.config.update("jax_compilation_cache_dir", ...)` before importing jaxdem), jaxdem leaves
  it as it is.

JAX caches only XLA's compilation; tracing and lowering would still run in every process. For
jaxdem's large kernels `jaxdem._traces` keeps the traced programs too, in a `jaxdem-traces`
folder inside this one (`JAXDEM_TRACE_CACHE=off` switches that part off).
"""

from __future__ import annotations

import os
import pathlib
import tempfile

_OFF = {"0", "off", "false", "no"}

#: Programs that compile faster than this (s) are not written to the cache.
MIN_COMPILE_SECONDS = 0.5


def default_cache_dir() -> pathlib.Path:
    """`$JAXDEM_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxdem/xla`, else `~/.cache/jaxdem/xla`."""
    if os.environ.get("JAXDEM_CACHE_DIR"):
        return pathlib.Path(os.environ["JAXDEM_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    return pathlib.Path(base).expanduser() / "jaxdem" / "xla"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> pathlib.Path | None:
    """Use JAX's persistent compilation cache in `path` (default `default_cache_dir()`).

    Returns the folder in use, or None when the cache is switched off
    (`JAXDEM_COMPILATION_CACHE=off`) or cannot be created. A folder JAX already uses is kept
    (and returned) unless `path` is given explicitly.
    """
    import jax

    if path is None and os.environ.get("JAXDEM_COMPILATION_CACHE", "").lower() in _OFF:
        return None
    current = jax.config.jax_compilation_cache_dir
    if path is None and current:
        return pathlib.Path(current)
    folder = pathlib.Path(path) if path is not None else default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return folder


def write_atomic(path: str | os.PathLike, data: bytes | bytearray) -> None:
    """Write `data` to `path` through a temporary file of its own in the same folder, synced,
    then renamed over `path`: a reader never sees half a file (a killed process leaves the old
    file or none), and two writers never share a temporary name. Used for checkpoints
    (`jaxdem._chunks`) and traced programs (`jaxdem._traces`)."""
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
