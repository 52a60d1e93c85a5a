"""Oblique impacts in float32 against float64: a random box, both solvers (docs/model.md §9.11).

Test 4's alumina sphere (R = 2.5 mm) on a rigid plane: 0.5–89.5°, 2 mm/s–5 m/s (log-uniform),
mu 0–0.8, alpha_d 0–0.5, w 0.1–5 J/m^2 for DMT and JKR, spin on a third of the lanes; 64 impacts
per law and seed, two seeds. Prints, per solver and law, how many float32 impacts converged,
how many decide sliding or capture otherwise than float64, and the largest differences of e_t,
e and R omega'/V among the rebounds that both call converged; with both solvers, also Gear
against the diffrax chain in float64.

    python scripts/examples/oblique_float32.py                  # both solvers, ~3 min
    python scripts/examples/oblique_float32.py --solver gear --seeds 1 --lanes 16   # a quick look
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxdem.paper._chung_ooi import TESTS, material  # noqa: E402
from jaxdem.studies import oblique_impact_components  # noqa: E402

RADIUS = 2.5e-3
LAWS = ("elastic", "dmt", "jkr")


def draw(seed: int, lanes: int):
    """The box's impacts for one seed: per law, (normal, tangential velocity, mu, keywords)."""
    rng = np.random.default_rng(seed)
    theta = np.radians(rng.uniform(0.5, 89.5, lanes))
    mu = rng.uniform(0.0, 0.8, lanes)
    mat = material(TESTS[4]["materials"][0])
    base = {k: mat[k] for k in ("youngs_modulus", "poisson_ratio", "density")}
    for law in LAWS:
        speed = np.exp(rng.uniform(np.log(0.002), np.log(5.0), lanes))
        kw = base | dict(radius=RADIUS, model=law, alpha_d=rng.uniform(0.0, 0.5, lanes))
        if law != "elastic":
            kw["surface_energy"] = rng.uniform(0.1, 5.0, lanes)
        spin = rng.uniform(-1.0, 1.0, lanes) * speed / RADIUS * (rng.uniform(size=lanes) < 0.3)
        kw["omega0"] = spin
        yield law, speed, speed * np.cos(theta), speed * np.sin(theta), mu, kw


def _largest(out32, out64, mask, field: str, scale=1.0) -> float:
    """max |float32 - float64| of `field` (times `scale`) over the lanes of `mask`."""
    a, b = (np.asarray(getattr(o, field), float) for o in (out32, out64))
    return float(np.max((np.abs(a - b) * scale)[mask]))


def solvers_agree(seeds: int, lanes: int) -> None:
    """Gear against the diffrax chain on the same box, float64: decisions and largest differences."""
    for seed in range(seeds):
        for law, _, vn, vt, mu, kw in draw(seed, lanes):
            gear, chain = (oblique_impact_components(vn, vt, mu, solver=s, **kw)
                           for s in ("gear", "diffrax"))  # fmt: skip
            ok = np.asarray(gear.converged) & np.asarray(chain.converged)
            other = sum(int((ok & (np.asarray(getattr(gear, f)) != np.asarray(getattr(chain, f))))
                            .sum()) for f in ("sliding", "stuck"))  # fmt: skip
            rebound = ok & ~np.asarray(chain.stuck)
            d = _largest(gear, chain, rebound, "tangential_restitution") if rebound.any() else 0.0
            print(f"float64 seed {seed} {law:8s} gear/diffrax: converged {int(ok.sum())}/{lanes}, "
                  f"decisions otherwise {other}, max |de_t| {d:.1e}")  # fmt: skip


def compare(solver: str, seeds: int, lanes: int) -> None:
    totals = {law: dict(converged=0, n=0, decisions=0, e_t=0.0, e=0.0, spin=0.0) for law in LAWS}
    for seed in range(seeds):
        for law, speed, vn, vt, mu, kw in draw(seed, lanes):
            out64 = oblique_impact_components(vn, vt, mu, solver=solver, **kw)
            with jax.enable_x64(False):
                f32 = {k: jnp.asarray(v, jnp.float32) if isinstance(v, np.ndarray) else v
                       for k, v in kw.items()}  # fmt: skip
                args = (jnp.asarray(x, jnp.float32) for x in (vn, vt, mu))
                out32 = oblique_impact_components(*args, solver=solver, **f32)
            ok32 = np.asarray(out32.converged)
            ok = ok32 & np.asarray(out64.converged)
            t = totals[law]
            t["converged"] += int(ok32.sum())
            t["n"] += lanes
            for flag in ("sliding", "stuck"):
                t["decisions"] += int((ok & (np.asarray(getattr(out32, flag)) !=
                                             np.asarray(getattr(out64, flag)))).sum())  # fmt: skip
            rebound = ok & ~np.asarray(out64.stuck)
            if not rebound.any():
                continue

            pairs = (out32, out64, rebound)
            t["e_t"] = max(t["e_t"], _largest(*pairs, "tangential_restitution"))
            t["e"] = max(t["e"], _largest(*pairs, "normal_restitution"))
            t["spin"] = max(t["spin"], _largest(*pairs, "angular_velocity", RADIUS / speed))
    for law, t in totals.items():
        print(f"{solver:8s} {law:8s} converged in float32 {t['converged']}/{t['n']}, decisions "
              f"otherwise {t['decisions']}, max |de_t| {t['e_t']:.1e}, |de| {t['e']:.1e}, "
              f"|dR omega'/V| {t['spin']:.1e}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=("gear", "diffrax", "both"), default="both")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--lanes", type=int, default=64, help="impacts per law and seed")
    args = parser.parse_args()
    for solver in ("gear", "diffrax") if args.solver == "both" else (args.solver,):
        compare(solver, args.seeds, args.lanes)
    if args.solver == "both":
        solvers_agree(args.seeds, args.lanes)


if __name__ == "__main__":
    main()
