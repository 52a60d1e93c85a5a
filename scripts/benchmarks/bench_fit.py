"""A curve fit, cold and warm: `jaxdem.fit_restitution_curve` against an earlier revision.

    python scripts/benchmarks/bench_fit.py --against 5f54807     # that commit against the work tree
    python scripts/benchmarks/bench_fit.py --rounds 1            # the work tree alone
    python scripts/benchmarks/bench_fit.py --against 5f54807 --float32   # JAX's x64 mode off

Fits $\\alpha_d$, $F_{h0}$ and $p_f$ (elastic-plastic, 10 points from 0.3 to 3 m/s, noiseless
data simulated at the fit's step count) from a start 10-50 % off, and reports the first call
(tracing, compilation and the fit; the compilation and trace caches off, so every child starts
cold), the second call (the fit alone), the iterations, the largest relative error of the
fitted values, and the size of the fit's program (jaxpr equations, nested ones included: what
XLA compiles). Each revision runs in a child process (the earlier one from a `git worktree` in
a temporary folder), alternating over `--rounds` rounds: the machine is shared and noisy, so
compare within a round.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import pathlib

from _children import ROOT, caches_off, checkout, run_child

CHILD = r"""
import json, os, time
import jax, numpy as np
jax.config.update("jax_enable_x64", os.environ.get("BENCH_FLOAT32") != "1")
import jaxdem
if hasattr(jaxdem, "configure"):  # (an earlier revision: set at import)
    jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)
try:  # the fit's own module (since the studies folder was split), else an earlier revision's
    from jaxdem.studies import _curve_fit as _calibrate
    from jaxdem.studies._calibrate import CALIBRATION_STEPS
except ImportError:
    from jaxdem import _calibrate
    CALIBRATION_STEPS = _calibrate.CALIBRATION_STEPS

truth = jaxdem.limestone(alpha_d=0.3, adhesion_force=-2.64e-9, yield_strength=300e6)
v0 = np.geomspace(0.3, 3.0, 10)
steps = CALIBRATION_STEPS
e = np.asarray(jaxdem.impact(truth, v0, "elastic-plastic", steps_per_contact=steps).restitution)
start = jaxdem.limestone(alpha_d=0.2, adhesion_force=-2.0e-9, yield_strength=400e6)

# The size of the program: trace the fit once (inputs as `fit_restitution_curve` passes them).
captured = {}
inner = _calibrate._fit_curve
_calibrate._fit_curve = lambda *a: captured.setdefault("args", a) and inner(*a)
t = time.perf_counter()
fit = jaxdem.fit_restitution_curve(v0, e, start, "elastic-plastic")
first = time.perf_counter() - t
_calibrate._fit_curve = inner
t = time.perf_counter()
fit = jaxdem.fit_restitution_curve(v0, e, start, "elastic-plastic")
second = time.perf_counter() - t

a = captured["args"]
from jax._src import core
def size(j):
    return sum(1 + sum(size(s) for s in core.jaxprs_in_params(q.params)) for q in j.eqns)
# (config, names, the arrays ..., max_iter: the arrays are 4 before the traced step count, 5
# since)
jaxpr = jax.make_jaxpr(lambda *x: inner._fun(a[0], a[1], *x, a[-1]))(*a[2:-1])
truth_values = np.array([0.3, -2.64e-9, 300e6])
print("RESULT " + json.dumps(dict(
    first=first, second=second, iterations=int(fit.iterations), converged=bool(fit.converged),
    error=float(np.max(np.abs(fit.values / truth_values - 1))), equations=size(jaxpr.jaxpr),
)))
"""


def child(tree: pathlib.Path, float32: bool) -> dict:
    env = caches_off(dict(os.environ, BENCH_FLOAT32="1" if float32 else "0"))
    return run_child(CHILD, env, tree=tree)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", help="a git revision to compare with (e.g. 5f54807)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--float32", action="store_true", help="JAX's x64 mode off")
    args = parser.parse_args()
    settings = [("work tree", ROOT)]
    with contextlib.ExitStack() as stack:
        if args.against:
            settings.insert(0, (args.against, stack.enter_context(checkout(args.against))))
        rows = [
            (r, name, child(tree, args.float32))
            for r in range(args.rounds)
            for name, tree in settings
        ]
    print("float32" if args.float32 else "float64")
    print("| round | code | first call (s) | second call (s) | iterations | max rel. error | "
          "jaxpr equations |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for r, name, res in rows:
        print(
            f"| {r} | {name} | {res['first']:.1f} | {res['second']:.2f} | {res['iterations']}"
            f"{'' if res['converged'] else ' (not converged)'} | {res['error']:.1e} | "
            f"{res['equations']} |"
        )


if __name__ == "__main__":
    main()
