"""The work queue against lockstep, on a batch whose impacts need very different step counts.

The decided box of `scripts/examples/decided_box.py` (elastic-plastic; R_eff 10 nm-10 um x 7, v0 1 mm/s-
30 m/s x 8, p_f 10 MPa-3 GPa x 4, alpha_d in {0, 0.2, 0.5, 1}: 896 impacts, tiled 4 times), in
one run: `gear_solve_lanes` in lockstep (every lane runs until the slowest impact ends: the cost
follows the largest step count) and as a work queue through `--lanes` lanes (a lane whose
impact ends takes the next one: the cost follows the mean). Prints the wall time of each, the
mean and largest step counts, the ideal queue (greedy list scheduling of the measured step
counts) and the largest difference between the two results.

    python scripts/benchmarks/bench_queue.py [--lanes 512] [--repeats 2]
"""

from __future__ import annotations

import argparse
import heapq
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
import jaxdem.studies._lane_solve as impact_module  # noqa: E402
from jaxdem.contact._model import make_model  # noqa: E402

jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)


def box() -> tuple[jaxdem.Params, jax.Array]:
    r = np.geomspace(1e-8, 1e-5, 7)
    v = np.geomspace(1e-3, 30, 8)
    pf = np.geomspace(1e7, 3e9, 4)
    a = np.array([0.0, 0.2, 0.5, 1.0])
    r, v, pf, a = (np.tile(m.ravel(), 4) for m in np.meshgrid(r, v, pf, a, indexing="ij"))
    p = jaxdem.limestone(r_eff=r, yield_strength=pf, alpha_d=a)
    params = jaxdem.Params(*(jnp.broadcast_to(jnp.asarray(x, float), r.shape) for x in p))
    return params, jnp.asarray(v)


def run(lanes: int, params, v0, repeats: int):
    """Best wall time of `repeats` calls (after one to compile), the queue through `lanes` lanes."""
    # Exactly `lanes` (the library picks its own, `queue_lanes`, and widens a large batch's).
    impact_module.queue_lanes = lambda n: lanes if n > lanes else None
    config = impact_module.ImpactConfig(model=make_model("elastic-plastic"))
    steps = float(impact_module.DEFAULT_STEPS_PER_CONTACT)
    solve = jax.jit(lambda p, v: impact_module._solve_lanes(config, p, v, steps))
    out = jax.block_until_ready(solve(params, v0))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(solve(params, v0))
        times.append(time.perf_counter() - t)
    return min(times), {k: np.asarray(x) for k, x in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lanes", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    params, v0 = box()
    n = v0.shape[0]
    t_lock, lock = run(10 * n, params, v0, args.repeats)  # more lanes than impacts: lockstep
    t_queue, queue = run(args.lanes, params, v0, args.repeats)
    steps = lock["n_steps"].astype(int)
    heap = [0] * args.lanes
    for s in steps:
        heapq.heappush(heap, heapq.heappop(heap) + s)
    print(f"{n} impacts, steps mean {steps.mean():.0f}, max {steps.max()}")
    print(f"lockstep ({n} lanes):       {t_lock:.2f} s  ({steps.max()} iterations)")
    print(f"queue ({args.lanes} lanes):        {t_queue:.2f} s  (ideal {max(heap)} iterations)")
    print(f"speed-up {t_lock / t_queue:.2f}x")
    same = all(np.array_equal(lock[k], queue[k]) for k in ("status", "n_steps"))
    de = np.nanmax(np.abs(lock["restitution"] - queue["restitution"]))
    print(f"same status and steps: {same}; max |de| = {de:.1e}")


if __name__ == "__main__":
    main()
