"""Test configuration: float64 by default (float32 is tested explicitly where it matters).

Compiled XLA programs are cached on disk for the session (and for the notebook kernels the
tests start), so a program compiled once is not compiled again by another process.
"""

import os
import pathlib

import jax

_CACHE = pathlib.Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_enable_x64", True)
