"""Time per lane per Gear iteration, lane by lane (`vmap` of one impact) against the batched solve.

The table of issue 12: float64, elastic limestone impacts, 100 steps per contact time, v0
0.05-5 m/s, R_eff 0.1-1 um (shuffled), for 1, 64, 1024 and 8192 lanes, in one run:

- "vmap": the per-lane solve (`jaxdem.studies._lane_solve._solve`) under `jax.vmap` — which now reaches
  the batched loop too (`jaxdem.integrate._lanes`: its `custom_vmap` merges the mapped axis into the
  lanes), so the two rows measure the same loop; before, every lane did the event locator, the
  jump and the restart at every step;
- "batch": `jaxdem.impact`, i.e. `gear_solve_lanes`, which screens every lane cheaply and lands
  only the lanes whose step may hold a crossing.

Also the bytes per lane of the batched solve's loop state (at 8192 lanes), and both paths'
largest difference in e.

    python scripts/benchmarks/bench_steps.py            # 1, 64, 1024, 8192 lanes
    python scripts/benchmarks/bench_steps.py --smoke    # 1 and 64 lanes
    python scripts/benchmarks/bench_steps.py --against ecea36a --rounds 3

With `--against`, the same batches of 1024 and 8192 impacts through the public
`jaxdem.impact` (which runs a large batch as a work queue), timed in child processes that
alternate between that revision (a temporary `git worktree`) and the work tree, `--rounds`
times, best of 7 warm calls each: the machine is shared and noisy, so compare within a round.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
from jaxdem.contact._model import make_model  # noqa: E402
from jaxdem.studies._lane_solve import ImpactConfig, _solve, _solve_lanes  # noqa: E402

jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _children import ROOT, checkout, run_child  # noqa: E402

STEPS = 100

#: The `--against` child: public API only, so that any revision runs it.
CHILD = """
import json, time
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
import jaxdem
if hasattr(jaxdem, "configure"):  # (an earlier revision: set at import)
    jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)
result = {}
for n in (1024, 8192):
    rng = np.random.default_rng(0)
    v0 = np.geomspace(0.05, 5.0, n)
    r = np.geomspace(0.1e-6, 1e-6, n)
    rng.shuffle(r)
    p = jaxdem.limestone(r_eff=jnp.asarray(r), alpha_d=0.3)
    call = lambda: jaxdem.impact(p, jnp.asarray(v0), "elastic", steps_per_contact=STEPS)
    out = call()
    jax.block_until_ready(out.restitution)
    best = float("inf")
    for _ in range(7):
        t = time.perf_counter()
        jax.block_until_ready(call().restitution)
        best = min(best, time.perf_counter() - t)
    result[str(n)] = [best, float(np.max(out.n_steps)), float(np.mean(out.restitution))]
print("RESULT " + json.dumps(result))
""".replace("STEPS", repr(STEPS))


def lanes(n: int):
    rng = np.random.default_rng(0)
    v0 = np.geomspace(0.05, 5.0, n)
    r = np.geomspace(0.1e-6, 1e-6, n)
    rng.shuffle(r)
    p = jaxdem.limestone(r_eff=r, alpha_d=0.3)
    params = jaxdem.Params(*(jnp.broadcast_to(jnp.asarray(x, float), (n,)) for x in p))
    return params, jnp.asarray(v0)


def timed(f, *args, repeat: int = 3) -> tuple[float, dict]:
    out = jax.block_until_ready(f(*args))
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = jax.block_until_ready(f(*args))
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument("--against", help="a git revision to compare with (e.g. ecea36a)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.against:
        against(args.against, args.rounds)
        return
    config = ImpactConfig(model=make_model("elastic"))
    steps = float(STEPS)
    per_lane = jax.jit(
        lambda p, v: jax.vmap(functools.partial(_solve, config), (0, 0, None))(p, v, steps)
    )
    batch = jax.jit(lambda p, v: _solve_lanes(config, p, v, steps))
    print(
        "| lanes | vmap impacts/s | vmap ns per lane-step | batch impacts/s | "
        "batch ns per lane-step | speed-up | max |de| |"
    )
    print("|---|---|---|---|---|---|---|")
    for n in (1, 64) if args.smoke else (1, 64, 1024, 8192):
        params, v0 = lanes(n)
        t_old, old = timed(per_lane, params, v0)
        t_new, new = timed(batch, params, v0)
        iterations = float(np.max(np.asarray(new["n_steps"])))  # lockstep: the slowest lane
        de = float(
            np.nanmax(np.abs(np.asarray(old["restitution"]) - np.asarray(new["restitution"])))
        )
        print(
            f"| {n} | {n / t_old:.0f} | {t_old / (n * iterations) * 1e9:.0f} | {n / t_new:.0f} | "
            f"{t_new / (n * iterations) * 1e9:.0f} | {t_old / t_new:.2f}x | {de:.1e} |"
        )
    # The loop state of one lane: the 6-value Nordsieck vector, dt, the base step, the time of
    # the last restart and the time since (4), the phase, the history h_U, h_A, yielded (3),
    # the status and step count, and 3 integrals; plus the lane's law coefficients (8) and
    # contact step. Nothing grows with the number of steps.
    floats = 6 + 4 + 2 + 3 + 8 + 1
    print(f"loop state: {floats * 8 + 4 * 4} bytes per lane in float64 (bounded)")


def against(revision: str, rounds: int) -> None:
    """The batches through `jaxdem.impact`, `revision` and the work tree alternating."""
    with contextlib.ExitStack() as stack:
        settings = [(revision, stack.enter_context(checkout(revision))), ("work tree", ROOT)]
        rows = [
            (r, name, run_child(CHILD, dict(os.environ), tree=tree))
            for r in range(rounds)
            for name, tree in settings
        ]
    print("best of 7 warm calls of jaxdem.impact, s (ns per lane-step: over impacts x max steps)")
    print("| round | code | 1024 impacts | 8192 impacts | mean e (8192) |")
    print("|---|---|---|---|---|")
    for r, name, res in rows:
        cells = [
            f"{res[n][0]:.3f} ({res[n][0] / (int(n) * res[n][1]) * 1e9:.0f} ns)"
            for n in ("1024", "8192")
        ]
        print(f"| {r} | {name} | {cells[0]} | {cells[1]} | {res['8192'][2]:.15f} |")


if __name__ == "__main__":
    main()
