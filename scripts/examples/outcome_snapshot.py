"""Every outcome field of every contact law on a fixed grid, saved, to compare two revisions bit
for bit (a refactoring must not change a number).

The grid: 24 speeds 0.02-8 m/s (log), limestone, alpha_d 0 and 0.3, for each of the five laws
(elastic, elastic-plastic, jkr, dmt, thornton-ning), float64: the batched direct call (every
field of `Outcome`), one impact, `jit(vmap(impact))` over 8 speeds, and a `grad` of the summed
restitution w.r.t. alpha_d.

    python scripts/examples/outcome_snapshot.py before.npz        # at one revision
    python scripts/examples/outcome_snapshot.py after.npz         # at the other
    python scripts/examples/outcome_snapshot.py --compare before.npz after.npz
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def snapshot(path: str) -> None:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import jaxdem

    out = {}
    v0 = jnp.asarray(np.geomspace(0.02, 8.0, 24))
    for model in ("elastic", "elastic-plastic", "jkr", "dmt", "thornton-ning"):
        for alpha in (0.0, 0.3):
            p = jaxdem.limestone(alpha_d=alpha)
            for field, x in jaxdem.impact(p, v0, model=model)._asdict().items():
                if x is not None and not isinstance(x, tuple):
                    out[f"{model}/{alpha}/{field}"] = np.asarray(x)
            out[f"{model}/{alpha}/one_e"] = np.asarray(
                jaxdem.impact(p, 1.3, model=model).restitution
            )
            e = jax.jit(jax.vmap(lambda v, p=p, m=model: jaxdem.impact(p, v, model=m).restitution))
            out[f"{model}/{alpha}/vmap_e"] = np.asarray(e(v0[:8]))

    def e_sum(a):
        p = jaxdem.limestone(alpha_d=a)
        return jaxdem.impact(p, v0[:6], model="elastic-plastic").restitution.sum()

    out["grad"] = np.asarray(jax.grad(e_sum)(0.2))
    np.savez(path, **out)
    print(f"{len(out)} arrays in {path}")


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    if set(a) != set(b):
        print("different arrays:", sorted(set(a) ^ set(b)))
        return 1
    differ = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    print(
        f"{len(a)} arrays, {len(differ)} differ" + (f": {differ}" if differ else " (bit for bit)")
    )
    return 1 if differ else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--compare", action="store_true")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.paths)
    snapshot(args.paths[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
