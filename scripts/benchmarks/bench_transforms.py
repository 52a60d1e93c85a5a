"""Every path a JAX user takes through `jaxdem.impact`, each against its baseline in the same run.

For each model (elastic, elastic-plastic; float64; limestone at R_eff 0.3 um, alpha_d 0.2,
v0 log-spaced 0.1-5 m/s) and batch size:

- direct: `jaxdem.impact(p, v)` on a concrete batch (host threads where it splits);
- direct (1 thread): the same call from a worker thread, where jaxdem runs a batch in one
  call on one core: the baseline of `jit(vmap)` at the same thread count (a program inside a
  user's `jit` is one XLA computation, which XLA:CPU runs on one core);
- jit: `jax.jit(lambda v: impact(p, v))`, the batch inside the user's program;
- jit(vmap): `jax.jit(jax.vmap(lambda v: impact(p, v)))`, the idiom of the design;
- grad(alpha_d), grad(Params): `jax.grad` of the batch's summed restitution, against `jit`
  (the forward call of the same batch); jvp(alpha_d): one tangent direction;
- one impact: `grad` of one impact's restitution against its forward call (both jitted).

The rounds alternate the paths, so a slow minute of this shared machine slows all of them;
each figure is the median of the rounds.

    python scripts/benchmarks/bench_transforms.py                 # 2048 and 8192 impacts, both models
    python scripts/benchmarks/bench_transforms.py --sizes 1024 --rounds 3 --models elastic
    python scripts/benchmarks/bench_transforms.py --dtype float32
"""

from __future__ import annotations

import argparse
import concurrent.futures
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np


def timed(f, *args) -> float:
    t = time.perf_counter()
    jax.block_until_ready(f(*args))
    return time.perf_counter() - t


def paths(jaxdem, model: str, n: int, dtype):
    p = jaxdem.limestone(alpha_d=0.2)
    p = jaxdem.Params(*(jnp.asarray(x, dtype) for x in p))
    v = jnp.asarray(np.geomspace(0.1, 5.0, n), dtype)

    def e_sum(params, v):
        return jaxdem.impact(params, v, model).restitution.sum()

    def with_alpha(a):
        return p._replace(alpha_d=a)

    forward = jax.jit(lambda v: jaxdem.impact(p, v, model).restitution)
    worker = concurrent.futures.ThreadPoolExecutor(1)
    out = {
        "direct": lambda: jaxdem.impact(p, np.asarray(v), model).restitution,
        "direct (1 thread)": lambda: worker.submit(
            lambda: jax.block_until_ready(jaxdem.impact(p, np.asarray(v), model).restitution)
        ).result(),
        "jit": lambda: forward(v),
        "jit(vmap)": (lambda f: lambda: f(v))(
            jax.jit(jax.vmap(lambda vi: jaxdem.impact(p, vi, model).restitution))
        ),
        "grad(alpha_d)": (lambda f: lambda: f(p.alpha_d))(
            jax.jit(jax.grad(lambda a: e_sum(with_alpha(a), v)))
        ),
        "grad(Params)": (lambda f: lambda: f(p))(jax.jit(jax.grad(lambda q: e_sum(q, v)))),
        "jvp(alpha_d)": (lambda f: lambda: f(p.alpha_d))(
            jax.jit(lambda a: jax.jvp(lambda b: e_sum(with_alpha(b), v), (a,), (jnp.ones_like(a),)))
        ),
    }
    one_v = v[n // 2]
    one_f = jax.jit(lambda a: jaxdem.impact(with_alpha(a), one_v, model).restitution)
    one_g = jax.jit(jax.grad(lambda a: jaxdem.impact(with_alpha(a), one_v, model).restitution))
    out["one"] = lambda: one_f(p.alpha_d)
    out["one grad"] = lambda: one_g(p.alpha_d)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", default="2048,8192")
    ap.add_argument("--models", default="elastic,elastic-plastic")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--dtype", default="float64", choices=("float64", "float32"))
    ap.add_argument("--only", default=None, help="comma-separated path names")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import jaxdem

    dtype = jnp.dtype(args.dtype)
    print(
        f"jaxdem {jaxdem.__version__}, jax {jax.__version__}, {args.dtype}, "
        f"{jax.devices()[0].device_kind}"
    )
    for model in args.models.split(","):
        for n in map(int, args.sizes.split(",")):
            only = args.only.split(",") if args.only else None
            med = measure(jaxdem, model, n, dtype, args.rounds, only)
            print(f"\n{model}, {n} impacts (median of {args.rounds} rounds)")
            for k, t in med.items():
                if k.startswith("one"):
                    base = med["one"]
                    print(f"  {k:14s} {t * 1e3:9.3f} ms   {t / base:6.2f}x one impact")
                elif k in ("direct", "direct (1 thread)", "jit", "jit(vmap)"):
                    print(
                        f"  {k:14s} {t * 1e3:9.1f} ms   {n / t:9.0f} impacts/s   "
                        f"{med['direct'] / t if 'direct' in med else float('nan'):5.2f}x direct"
                    )
                else:
                    print(f"  {k:14s} {t * 1e3:9.1f} ms   {t / med['jit']:6.2f}x forward (jit)")


def measure(jaxdem, model: str, n: int, dtype, rounds: int, only=None) -> dict[str, float]:
    """The median time (s) of every path (`paths`; `only`: these, with their baselines), the
    rounds alternating between them."""
    fs = paths(jaxdem, model, n, dtype)
    if only:
        fs = {k: f for k, f in fs.items() if k in list(only) + ["jit", "one"]}
    for f in fs.values():  # compile
        jax.block_until_ready(f())
    times = {k: [] for k in fs}
    for _ in range(rounds):
        for k, f in fs.items():
            times[k].append(timed(f))
    return {k: statistics.median(t) for k, t in times.items()}


if __name__ == "__main__":
    main()
