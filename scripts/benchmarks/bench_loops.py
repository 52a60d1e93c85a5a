"""XLA:CPU's small-loop kernels on and off: one impact, batches, and the cold compilation.

On the CPU, XLA runs every kernel of a while loop's body as a task of its own (30-50 ns each, a
Gear step has ~40), unless it compiles the whole loop as one function: it does so for loops
whose body moves fewer bytes than `xla_cpu_small_while_loop_byte_threshold` (1 KiB by default).
`jaxdem.configure()` raises the threshold (`jaxdem._runtime.xla`; off with `JAXDEM_XLA_LOOPS=off`).
This script times, in child processes that alternate between the two settings (the machine is
shared and noisy: compare the ratio, within one run):

- one elastic impact (best of 40 calls; 100 steps per contact, 562 Gear steps), and its
  compiled solve alone (`program_ms`: without the call's checks, layout and `Outcome`);
- batches of 64, 1024 and 8192 impacts (the lanes of `scripts/benchmarks/bench_steps.py`): ns per
  lane-step;
- the cold compilation of the one-impact program (first call, the compilation cache off);
- a curve fit (`fit_restitution_curve`, elastic-plastic, 3 parameters, 10 points: Levenberg–Marquardt
  around batched forward-mode Gear solves), first call (mostly compilation) and second call:
  the loops *around* the Gear loops are the ones to keep out of the threshold (`--no-fit`
  skips it).

    python scripts/benchmarks/bench_loops.py             # 2 rounds
    python scripts/benchmarks/bench_loops.py --rounds 1 --lanes 1 64
"""

from __future__ import annotations

import argparse
import json
import os

from _children import run_child

CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
import jaxdem
from jaxdem._runtime import xla
jaxdem.configure()  # the loops as JAXDEM_XLA_LOOPS says

def timed(f, repeat):
    out = jax.block_until_ready(f())
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = jax.block_until_ready(f())
        best = min(best, time.perf_counter() - t)
    return best, out

result = {"threshold": xla.loop_threshold()}
p = jaxdem.limestone(alpha_d=0.3)
t = time.perf_counter()
jax.block_until_ready(jaxdem.impact(p, 0.5, model="elastic", steps_per_contact=100))
result["compile_s"] = time.perf_counter() - t
best, out = timed(lambda: jaxdem.impact(p, 0.5, model="elastic", steps_per_contact=100), 40)
result["one_ms"] = best * 1e3
result["one_ns_step"] = best / float(out.n_steps) * 1e9
result["e"] = float(out.restitution)
# The compiled solve alone (the call's checks, layout and outcome are the rest).
from jaxdem.studies._impact import _impact_lanes, _to_lanes
from jaxdem.studies._lane_solve import ImpactConfig
from jaxdem.contact._model import make_model
lanes = _to_lanes(1, p, jnp.asarray(0.5))
config = ImpactConfig(model=make_model("elastic"))
try:  # the step count a traced input (since the revision after ecea36a)
    n = jnp.asarray(100.0)
    solve = lambda: _impact_lanes(config, *lanes, n)
    solve()
except TypeError:  # ... or a static setting
    config = ImpactConfig(model=make_model("elastic"), steps_per_contact=100)
    solve = lambda: _impact_lanes(config, *lanes)
result["program_ms"] = timed(solve, 40)[0] * 1e3
if sys.argv[2] == "fit":
    v0 = np.geomspace(0.06, 5.0, 10)
    e = np.asarray(jaxdem.impact(p, v0, "elastic-plastic").restitution)
    start = jaxdem.limestone(alpha_d=0.2, adhesion_force=-2.0e-9, yield_strength=400e6)
    for name, data in (("fit_first_s", e), ("fit_again_s", e * 1.0001)):
        t = time.perf_counter()
        jaxdem.fit_restitution_curve(v0, data, start, "elastic-plastic")
        result[name] = time.perf_counter() - t
for n in json.loads(sys.argv[1]):
    if n == 1:
        continue
    rng = np.random.default_rng(0)
    r = np.geomspace(0.1e-6, 1e-6, n)
    rng.shuffle(r)
    pn = jaxdem.limestone(r_eff=r, alpha_d=0.3)
    v0 = np.geomspace(0.05, 5.0, n)
    f = lambda: jaxdem.impact(pn, v0, model="elastic", steps_per_contact=100)
    best, out = timed(f, 3 if n > 1000 else 10)
    # The work queue keeps about the lanes busy; per lane-step over the sum of steps.
    result[f"batch{n}_ns"] = best / float(np.sum(out.n_steps)) * 1e9
    result[f"batch{n}_rate"] = n / best
    result[f"batch{n}_e"] = np.asarray(out.restitution).tolist()
print("RESULT " + json.dumps(result))
"""


def child(setting: str, lanes: list[int], fit: bool) -> dict:
    env = dict(os.environ, JAXDEM_COMPILATION_CACHE="off")
    if setting == "off":
        env["JAXDEM_XLA_LOOPS"] = "off"
    else:
        env.pop("JAXDEM_XLA_LOOPS", None)
    return run_child(CHILD, env, json.dumps(lanes), "fit" if fit else "-")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--lanes", type=int, nargs="+", default=[1, 64, 1024, 8192])
    parser.add_argument("--no-fit", action="store_true", help="skip the curve fit")
    args = parser.parse_args()
    rows = []
    for r in range(args.rounds):
        for setting in ("off", "on"):
            res = child(setting, args.lanes, not args.no_fit)
            rows.append((r, setting, res))
            print(f"round {r} {setting:>3s}: threshold {res['threshold']}", flush=True)
    cols = ["compile_s", "one_ms", "program_ms", "one_ns_step"]
    cols += [f"batch{n}_ns" for n in args.lanes if n != 1]
    cols += [] if args.no_fit else ["fit_first_s", "fit_again_s"]
    print("\n| round | loops | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 2) + "|")
    for r, setting, res in rows:
        print(f"| {r} | {setting} | " + " | ".join(f"{res[c]:.3g}" for c in cols) + " |")
    print("\nratio off/on (> 1: faster with one-function loops), per round:")
    for r in range(args.rounds):
        off = next(x for rr, s, x in rows if rr == r and s == "off")
        on = next(x for rr, s, x in rows if rr == r and s == "on")
        print(f"  round {r}: " + ", ".join(f"{c} {off[c] / on[c]:.2f}x" for c in cols))
        de = abs(off["e"] - on["e"])
        for n in args.lanes:
            if n != 1:
                a, b = off[f"batch{n}_e"], on[f"batch{n}_e"]
                de = max(
                    de, max(abs(x - y) for x, y in zip(a, b, strict=True) if x == x and y == y)
                )
        print(f"    largest |e_off - e_on| over every impact: {de:.1e}")


if __name__ == "__main__":
    main()
