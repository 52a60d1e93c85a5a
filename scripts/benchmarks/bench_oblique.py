"""Benchmark (not a test): a batched oblique Gear impact against a batched normal one, per lane-step.

    python scripts/benchmarks/bench_oblique.py [--lanes 1024] [--repeats 5] [--steps 400]

Issue 33's speed target: "a batched oblique impact costs at most 2x a normal impact per
lane-step". In one run, both compiled first (warm), best of `--repeats`:

- normal: `jaxdem.impact` over `--lanes` speeds (log-spaced 0.1-5 m/s), the non-adhesive
  Hertz-Tsuji case (`"elastic"` with `adhesion_force = 0`, limestone, alpha_d 0.3);
- oblique: `jaxdem.studies.oblique_impact(..., solver="gear")` over the same speeds, angles
  spread over 0-80 deg, friction 0.3, the same material and damping.

Time per lane-step = wall / (lanes x mean Gear steps per lane), and the ratio oblique/normal;
the oblique solve also without its front end (`solve_oblique_gear` on the same coefficients)
and compiled for the Hertz law alone (`law=HERTZ`: the other laws' formulas folded away).
Both run as one call on one core (`JAXDEM_THREADS=1` unless set: `jaxdem.impact` would split
a large CPU batch over host threads, the oblique solve does not), so the ratio compares the
steps, not the thread counts.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("JAXDEM_THREADS", "1")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402


def best_of(f, repeats: int) -> tuple[float, object]:
    """The best wall time of `repeats` calls of `f` (compiled by a first call), and its result."""
    out = jax.block_until_ready(f())

    def once() -> float:
        t = time.perf_counter()
        jax.block_until_ready(f())
        return time.perf_counter() - t

    return min(once() for _ in range(repeats)), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=400, help="Gear steps per contact time")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    import jaxdem
    import jaxdem.studies._oblique as front
    from jaxdem.integrate import solve_oblique_gear
    from jaxdem.integrate._oblique_normal import HERTZ
    from jaxdem.studies import oblique_impact

    jaxdem.configure()
    n = args.lanes
    p = jaxdem.limestone(alpha_d=0.3, adhesion_force=0.0)
    p = jaxdem.Params(*(jnp.asarray(x, jnp.float64) for x in p))
    speeds = np.geomspace(0.1, 5.0, n)
    angles = np.linspace(0.0, 80.0, n)[np.random.default_rng(0).permutation(n)]
    # The pair as the oblique solve's sphere on a flat: radius R_eff, mass m_eff (the density
    # times mass_factor), the preset's target; no adhesion, the same damping.
    names = ("youngs_modulus", "poisson_ratio", "target_youngs_modulus", "alpha_d")
    material = {name: float(getattr(p, name)) for name in names}
    material.update(radius=float(p.r_eff), density=float(p.density * p.mass_factor))

    def normal():
        return jaxdem.impact(p, speeds, "elastic", steps_per_contact=args.steps)

    def oblique():
        return oblique_impact(speeds, angles, 0.3, solver="gear", steps_per_contact=args.steps,
                              **material)  # fmt: skip

    t_normal, out_n = best_of(normal, args.repeats)
    t_oblique, out_o = best_of(oblique, args.repeats)
    # The oblique front end returns no step count: the same coefficients, solved once more by
    # the integrator with its steps (the front end's call, captured).
    captured = {}
    solve = front.solve_oblique_gear
    front.solve_oblique_gear = lambda q, s: captured.setdefault("p", q) and solve(q, s)
    oblique()
    front.solve_oblique_gear = solve
    end, steps_o = solve_oblique_gear(captured["p"], args.steps, with_steps=True)
    assert np.all(np.asarray(end.ok)) and np.all(np.asarray(out_o.converged))
    t_core, _ = best_of(lambda: solve_oblique_gear(captured["p"], args.steps), args.repeats)
    t_static, _ = best_of(
        lambda: solve_oblique_gear(captured["p"], args.steps, law=HERTZ), args.repeats
    )
    steps_n = float(np.mean(np.asarray(out_n.n_steps)))
    steps_o = float(np.mean(np.asarray(steps_o)))
    per_n = t_normal / (n * steps_n)
    per_o = t_oblique / (n * steps_o)
    per_core = t_core / (n * steps_o)
    per_static = t_static / (n * steps_o)
    print(
        f"jax {jax.__version__} on {jax.devices()[0].platform}, JAXDEM_THREADS="
        f"{os.environ['JAXDEM_THREADS']}, {n} lanes, {args.steps} steps per contact time, "
        f"best of {args.repeats}"
    )
    print(
        f"{'impact':28s} {'wall s':>8s} {'mean steps':>11s} {'ns / lane-step':>15s} {'ratio':>6s}"
    )
    rows = [
        ("normal (jaxdem.impact)", t_normal, steps_n, per_n),
        ("oblique (oblique_impact)", t_oblique, steps_o, per_o),
        ("oblique (solve_oblique_gear)", t_core, steps_o, per_core),
        ("oblique (law=HERTZ, static)", t_static, steps_o, per_static),
    ]
    for name, wall, steps, per in rows:
        print(f"{name:28s} {wall:8.3f} {steps:11.0f} {per * 1e9:15.1f} {per / per_n:6.2f}")


if __name__ == "__main__":
    main()
