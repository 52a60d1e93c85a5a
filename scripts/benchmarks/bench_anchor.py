"""jaxdem against the plain C Gear loop of scripts/benchmarks/anchors/gear_anchor.c, in one run.

The anchor integrates 4096 elastic adhesive impacts (limestone, R_eff = 0.3 um, alpha_d = 0.2,
v0 log-spaced from 0.01 to 1 m/s) one after another on one core, fixed step, no event landing.
This script builds it with the C compiler it finds (cc, gcc or clang; it says so when there is
none), runs it at 1000 steps per contact time, and runs jaxdem on the same 4096 impacts at its
default accuracy (400 steps per contact with event landing), batched, in float64: as
`jaxdem.impact` runs it (split over the machine's cores, `jaxdem._runtime.threads`), and in one
thread, core for core against the anchor. Both
restitutions are compared with a reference solve (jaxdem at 1600 steps), so the speeds are read
beside the accuracies they buy.

    python scripts/benchmarks/bench_anchor.py            # the full run
    python scripts/benchmarks/bench_anchor.py --smoke    # 256 impacts, a quick check
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import shutil
import subprocess
import tempfile
import time

import numpy as np

ANCHOR = pathlib.Path(__file__).resolve().parent / "anchors" / "gear_anchor.c"


def build_anchor() -> pathlib.Path | None:
    """Compile the anchor with -O3 -march=native; None (and a message) without a compiler."""
    cc = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
    if cc is None:
        print("no C compiler (cc, gcc, clang) on PATH: the anchor is not run")
        return None
    exe = pathlib.Path(tempfile.mkdtemp()) / "gear_anchor"
    cmd = [cc, "-O3", "-march=native", str(ANCHOR), "-lm", "-o", str(exe)]
    subprocess.run(cmd, check=True)
    print(f"built the anchor: {' '.join(cmd)}")
    return exe


def run_anchor(exe: pathlib.Path, steps: int) -> float:
    """Impacts per second of the anchor at `steps` steps per contact time (its own timing)."""
    out = subprocess.run([str(exe), str(steps)], capture_output=True, text=True, check=True).stdout
    print("  " + out.splitlines()[0])
    return float(re.search(r"([0-9.e+]+) impacts/s", out).group(1))


def run_jaxdem(n: int) -> tuple[dict[str, float], float]:
    """Impacts per second of jaxdem on the anchor's impacts (batched, float64), by the number
    of threads, and the largest difference of e from jaxdem at 1600 steps per contact."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxdem
    from jaxdem._runtime.threads import threads_for

    jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)

    v0 = 0.01 * 100.0 ** (np.arange(n) / (n - 1))
    p = jaxdem.limestone(alpha_d=0.2)
    rates = {}
    user = os.environ.get("JAXDEM_THREADS")
    # jaxdem's default (a batch split over the cores, `jaxdem._runtime.threads`), then one thread: core
    # for core against the anchor's one.
    for label, threads in (("default", str(threads_for(n))), ("one thread", "1")):
        os.environ["JAXDEM_THREADS"] = threads
        jaxdem.impact(p, v0, "elastic").restitution.block_until_ready()  # compile
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            out = jaxdem.impact(p, v0, "elastic")
            out.restitution.block_until_ready()
            best = min(best, time.perf_counter() - t)
        rates[f"{label}, {threads} thread{'s' * (threads != '1')}"] = n / best
        print(
            f"  jaxdem, 400 steps/contact with event landing: {n} impacts in {best:.3f} s, "
            f"{n / best:.3g} impacts/s ({threads} thread{'s' * (threads != '1')} of "
            f"{os.cpu_count()} cores), steps/impact {np.asarray(out.n_steps).mean():.0f}"
        )
    if user is None:
        os.environ.pop("JAXDEM_THREADS")
    else:
        os.environ["JAXDEM_THREADS"] = user
    fine = jaxdem.impact(p, v0, "elastic", steps_per_contact=1600)
    e, e_ref = np.asarray(out.restitution), np.asarray(fine.restitution)
    both = np.asarray(out.detached) & np.asarray(fine.detached)
    return rates, float(np.max(np.abs(e - e_ref)[both]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true")
    args = parser.parse_args()
    exe = build_anchor()
    c_rate = run_anchor(exe, 1000) if exe is not None else float("nan")
    rates, err = run_jaxdem(256 if args.smoke else 4096)
    for setting, rate in rates.items():
        print(
            f"jaxdem ({setting}) / C anchor (1 core, 1000 steps/contact): "
            f"{rate / c_rate:.2f}x the impacts/s"
        )
    print(
        f"jaxdem |e - e(1600 steps)| <= {err:.1e}; the anchor's error at 1000 steps: ~5e-5 "
        "(docs/model.md §4: a fixed-step Gear loses its order at the phase boundaries)"
    )


if __name__ == "__main__":
    main()
