"""Benchmark (not a test): what a call with a new batch size costs, compilation included.

    JAXDEM_COMPILATION_CACHE=off python scripts/benchmarks/bench_recompile.py

A compiled solve is specialised to its number of lanes; `jaxdem.impact` runs a batch of n <= 1024
impacts in the next power of four of lanes up to 64, then the next multiple of 64
(`jaxdem._runtime.threads.lane_bucket`). In one process, with
the persistent cache off: 3 impacts (compiles the 4-lane program), then 4 impacts (the same
size class: no compilation), then 5 (a new class: compiles the 16-lane program), each call timed
with its tracing and compilation. The difference between the last two is what a new batch size
cost every time before the size classes.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
from jaxdem._runtime.threads import lane_bucket  # noqa: E402

jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)


def main() -> None:
    params = jaxdem.limestone()
    print(f"{'impacts':>7s} {'lanes':>5s} {'first call s':>13s}")
    for n in (3, 4, 5):
        v0 = jnp.geomspace(0.5, 3.0, n)
        t = time.perf_counter()
        jaxdem.impact(params, v0, "elastic").restitution.block_until_ready()
        print(f"{n:7d} {lane_bucket(n):5d} {time.perf_counter() - t:13.2f}")


if __name__ == "__main__":
    main()
