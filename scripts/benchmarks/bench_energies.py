"""Exact energy integrals against per-step quadrature, in one run (issue 12, item 1).

Gear now takes the damping and hysteresis work and the contact time exactly from the
potentials (`ImpactSystem.antiderivatives`: differences at the events and ends of a solve); the
baseline, traced in the same process, is the quadrature it replaced (3-point Gauss–Legendre of
the integrands on every step: `antiderivatives` switched off for that trace). Elastic limestone
impacts, float64, 100 steps per contact time, v0 0.05-5 m/s, R_eff 0.1-1 um; the two variants
are timed alternately, seven rounds: impacts/s from each one's best round, the speed-up the
median of the rounds' ratios (the machine's load hits both alike).

    python scripts/benchmarks/bench_energies.py            # 1, 1024 and 8192 lanes
    python scripts/benchmarks/bench_energies.py --smoke    # 1 and 64 lanes
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
from jaxdem.contact._model import make_model  # noqa: E402
from jaxdem.integrate._system import ImpactSystem  # noqa: E402
from jaxdem.studies._lane_solve import ImpactConfig, _solve_lanes  # noqa: E402

jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)


def lanes(n: int):
    rng = np.random.default_rng(0)
    r = np.geomspace(0.1e-6, 1e-6, n)
    rng.shuffle(r)
    p = jaxdem.limestone(r_eff=r, alpha_d=0.3)
    params = jaxdem.Params(*(jnp.broadcast_to(jnp.asarray(x, float), (n,)) for x in p))
    return params, jnp.asarray(np.geomspace(0.05, 5.0, n))


def compiled(config, params, v0, exact: bool):
    """The batched solve compiled with exact integrals or with the quadrature."""
    saved = ImpactSystem.antiderivatives
    if not exact:
        ImpactSystem.antiderivatives = None
    try:
        solve = jax.jit(lambda p, v: _solve_lanes(config, p, v, jnp.asarray(100.0, v.dtype)))
        return solve.lower(params, v0).compile()
    finally:
        ImpactSystem.antiderivatives = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true")
    args = parser.parse_args()
    config = ImpactConfig(model=make_model("elastic"))  # (100 steps per contact: `compiled`)
    print(
        "| lanes | quadrature impacts/s | exact impacts/s | speed-up | max abs de | max rel dW_d |"
    )
    print("|---|---|---|---|---|---|")
    for n in (1, 64) if args.smoke else (1, 1024, 8192):
        params, v0 = lanes(n)
        f = {exact: compiled(config, params, v0, exact) for exact in (False, True)}
        out = {exact: jax.block_until_ready(f[exact](params, v0)) for exact in f}
        best = {False: np.inf, True: np.inf}
        ratios = []
        for _ in range(7):
            took = {}
            for exact in (False, True):
                t = time.perf_counter()
                jax.block_until_ready(f[exact](params, v0))
                took[exact] = time.perf_counter() - t
                best[exact] = min(best[exact], took[exact])
            ratios.append(took[False] / took[True])
        de = np.max(np.abs(np.asarray(out[True]["restitution"] - out[False]["restitution"])))
        wd = np.asarray(out[True]["energy_damping"]), np.asarray(out[False]["energy_damping"])
        dw = np.max(np.abs(wd[0] - wd[1]) / np.abs(wd[1]))
        print(
            f"| {n} | {n / best[False]:.0f} | {n / best[True]:.0f} | "
            f"{np.median(ratios):.2f}x | {de:.1e} | {dw:.1e} |"
        )


if __name__ == "__main__":
    main()
