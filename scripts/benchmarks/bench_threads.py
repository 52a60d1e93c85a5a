"""A large batch on one core against the same batch split over the cores (`jaxdem._runtime.threads`).

XLA:CPU runs a compiled Gear solve on one core. `jaxdem.impact` (and the sweeps and v_cs
searches, through `run_blocks`) split a large concrete batch on the CPU into interleaved
parts, one compiled call each, run at once from host threads. This script times the same
batches with `JAXDEM_THREADS=1` and with the default (the cores this process may use), in one
process, alternating, best of 5 warm calls each: elastic and elastic-plastic limestone
impacts, 100 steps per contact time, v0 0.05-5 m/s, R_eff 0.1-1 um (shuffled), float64.

It prints the wall time and the process's CPU time per lane-step (time over impacts x the
largest step count, as `bench_steps.py`) and the largest difference in any outcome between
the two (0: each lane's solve is independent of the others in its batch; NaN if one gives a
NaN where the other does not). "default" keeps a `JAXDEM_THREADS` of yours.

    python scripts/benchmarks/bench_threads.py            # 128 to 8192 impacts, both models (7 sizes)
    python scripts/benchmarks/bench_threads.py --smoke    # 256 elastic impacts
"""

from __future__ import annotations

import argparse
import functools
import os
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
from jaxdem._runtime.threads import host_threads, threads_for  # noqa: E402

jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)

FIELDS = ("restitution", "status", "n_steps", "max_overlap", "energy_damping", "contact_time")


def batch(n: int):
    rng = np.random.default_rng(0)
    v0 = np.geomspace(0.05, 5.0, n)
    r = np.geomspace(0.1e-6, 1e-6, n)
    rng.shuffle(r)
    return jaxdem.limestone(r_eff=r, alpha_d=0.3), v0


def timed(call) -> tuple[float, float, object]:
    out = call()
    jax.block_until_ready(out.restitution)
    wall = cpu = np.inf
    for _ in range(5):
        t, c = time.perf_counter(), time.process_time()
        jax.block_until_ready(call().restitution)
        wall = min(wall, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    return wall, cpu, out


def difference(a, b) -> float:
    """The largest |a - b|, NaN where one is NaN and the other is not (NaN = NaN counts as 0)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return float("nan")
    both = ~np.isnan(a)
    return float(np.max(np.abs(a[both] - b[both]), initial=0.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true")
    args = parser.parse_args()
    user = os.environ.get("JAXDEM_THREADS")  # the default: as this process would run it
    threads = host_threads()
    print(f"{threads} threads on this machine ({os.cpu_count()} cores)")
    print(
        "| model | impacts | parts | 1 thread: s | ns/lane-step (wall / CPU) | default: s | "
        "ns/lane-step (wall / CPU) | speed-up | max difference |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    models = ("elastic",) if args.smoke else ("elastic", "elastic-plastic")
    sizes = (256,) if args.smoke else (128, 256, 512, 1024, 2048, 4096, 8192)
    for model in models:
        for n in sizes:
            p, v0 = batch(n)
            call = functools.partial(jaxdem.impact, p, v0, model, steps_per_contact=100)
            runs = {}
            for setting in ("1", "", "1", ""):  # alternating: the machine is shared and noisy
                if setting:
                    os.environ["JAXDEM_THREADS"] = setting
                elif user is None:
                    os.environ.pop("JAXDEM_THREADS", None)
                else:
                    os.environ["JAXDEM_THREADS"] = user
                wall, cpu, out = timed(call)
                best = runs.get(setting)
                if best is None or wall < best[0]:
                    runs[setting] = (wall, cpu, out)
            (w1, c1, one), (wn, cn, many) = runs["1"], runs[""]
            steps = n * float(np.max(np.asarray(one.n_steps)))
            diff = max(difference(getattr(one, f), getattr(many, f)) for f in FIELDS)
            print(
                f"| {model} | {n} | {threads_for(n)} | {w1:.3f} | "
                f"{w1 / steps * 1e9:.0f} / {c1 / steps * 1e9:.0f} | "
                f"{wn:.3f} | {wn / steps * 1e9:.0f} / {cn / steps * 1e9:.0f} | {w1 / wn:.2f}x | "
                f"{diff:.1e} |"
            )


if __name__ == "__main__":
    main()
