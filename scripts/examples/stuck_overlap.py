"""`max_overlap` of impacts stuck before they turn, against the continued path and diffrax.

Every law on its preset (the paper's limestone for Tomas' laws and DMT, Thornton & Ning's
ammonium fluorescein on silicon for JKR and Thornton–Ning), a few damping factors and slow
speeds. For every impact that sticks, `jaxdem.impact`'s `max_overlap` (Gear and, unless
`--no-diffrax`, the diffrax reference) beside the largest overlap of the same impact continued
without the stuck test (`jaxdem.paper.ringing`, 20 000 Gear steps: the path's maximum; for a
particle that creeps towards equilibrium, how far it got). Prints one line per impact and, per
law, the largest relative difference among the impacts that turn.

    python scripts/examples/stuck_overlap.py
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdem  # noqa: E402
from jaxdem.paper import ringing  # noqa: E402

CASES = [
    ("elastic", "limestone", [0.2, 1.0, 2.0], [0.02, 0.05, 0.1]),
    ("elastic-plastic", "limestone", [1.0, 2.0], [0.05, 0.2, 0.5]),
    ("dmt", "limestone", [1.0, 2.0], [0.02, 0.05, 0.1]),
    ("jkr", "ammonium-fluorescein-silicon", [0.2, 1.0, 2.0, 5.0, 40.0], [0.1, 0.3, 0.5]),
    ("thornton-ning", "ammonium-fluorescein-silicon", [0.2, 1.0, 2.0], [0.3, 0.8, 1.2]),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-diffrax", action="store_true", help="Gear only")
    args = parser.parse_args()
    for model, material, alphas, speeds in CASES:
        worst = 0.0
        for alpha in alphas:
            p = jaxdem.material(material, alpha_d=alpha)
            v = np.asarray(speeds)
            gear = jaxdem.impact(p, v, model=model)
            ref = None if args.no_diffrax else jaxdem.impact(p, v, model=model, solver="diffrax")
            for i, speed in enumerate(speeds):
                if not bool(gear.stuck[i]):
                    continue
                path = ringing(p, speed, model=model, max_steps=20_000)[0]
                h = path["h"]
                turned = bool(np.any(path["hdot"] < 0))
                top = float(np.max(h))
                g = float(gear.max_overlap[i])
                line = (
                    f"{model:15s} alpha_d={alpha:5.2f} v0={speed:4.2f} m/s  steps={int(gear.n_steps[i]):6d}"
                    f"  gear {g:.7e} m  path max {top:.7e} m ({'turns' if turned else 'creeps'})"
                    f"  gear/path - 1 = {g / top - 1:+.1e}"
                )
                if ref is not None:
                    line += f"  gear/diffrax - 1 = {g / float(ref.max_overlap[i]) - 1:+.1e}"
                print(line, flush=True)
                if turned:
                    worst = max(worst, abs(g / top - 1))
        print(f"{model}: largest |gear/path - 1| among the impacts that turn: {worst:.1e}\n")


if __name__ == "__main__":
    main()
