"""Test configuration: float64 by default (float32 is tested explicitly where it matters)."""

import jax

jax.config.update("jax_enable_x64", True)
