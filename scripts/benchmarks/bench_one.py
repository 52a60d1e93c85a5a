"""One impact, call by call: `jaxdem.impact` against an earlier revision, in one run.

    python scripts/benchmarks/bench_one.py --against a2dfe3b     # that commit against the work tree
    python scripts/benchmarks/bench_one.py                       # the work tree, loops on and off

Times the best of 200 calls of `jaxdem.impact(limestone(), v0)` (float64; elastic at 0.5 m/s
and 100 steps per contact, and the default elastic-plastic model at 1 m/s and 400 steps per
contact), and, in the work tree, its compiled solve alone. Each setting runs in a child
process (the earlier revision from a `git worktree` in a temporary folder; the work tree with
XLA's small-loop kernels on and off, `jaxdem.configure`), alternating over `--rounds` rounds: the
machine is shared and noisy, so compare within a round. Compiled programs come from the
persistent cache where it has them; compilation is not timed.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import pathlib

from _children import ROOT, checkout, run_child

CHILD = r"""
import json, time
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
import jaxdem
if hasattr(jaxdem, "configure"):  # (an earlier revision: set at import)
    jaxdem.configure()  # the command line's caches and XLA options (JAXDEM_* variables)

def best(f, repeat=200):
    jax.block_until_ready(f())
    b = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(f())
        b = min(b, time.perf_counter() - t)
    return b * 1e3

p = jaxdem.limestone()
cases = {"elastic": (0.5, "elastic", 100), "elastic-plastic": (1.0, "elastic-plastic", 400)}
result = {}
for name, (v0, model, steps) in cases.items():
    call = lambda: jaxdem.impact(p, v0, model, steps_per_contact=steps)
    result[name] = best(call)
    result[name + " steps"] = int(call().n_steps)
    try:  # the compiled solve alone (this revision's internals)
        from jaxdem.studies._impact import _impact_lanes, _to_lanes
        from jaxdem.studies._lane_solve import ImpactConfig
        from jaxdem.contact._model import resolve_model
        lanes = _to_lanes(1, p, jnp.asarray(v0))
        config = ImpactConfig(model=resolve_model(model))
        try:  # the step count a traced input (since the revision after ecea36a)
            n = jnp.asarray(float(steps))
            solve = lambda: _impact_lanes(config, *lanes, n)
            solve()
        except TypeError:  # ... or a static setting
            config = ImpactConfig(model=resolve_model(model), steps_per_contact=steps)
            solve = lambda: _impact_lanes(config, *lanes)
        result[name + " solve"] = best(solve)
    except (ImportError, TypeError, AttributeError):
        pass
print("RESULT " + json.dumps(result))
"""


def child(tree: pathlib.Path, loops: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAXDEM_XLA_LOOPS")}
    if loops is not None:
        env["JAXDEM_XLA_LOOPS"] = loops
    return run_child(CHILD, env, tree=tree)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", help="a git revision to compare with (e.g. a2dfe3b)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    settings = [("work tree, loops on", ROOT, None), ("work tree, loops off", ROOT, "off")]
    with contextlib.ExitStack() as stack:
        if args.against:
            settings.insert(0, (args.against, stack.enter_context(checkout(args.against)), None))
        rows = [
            (r, name, child(tree, loops))
            for r in range(args.rounds)
            for name, tree, loops in settings
        ]
    cases = ("elastic", "elastic-plastic")
    print("best of 200 calls, ms (the compiled solve alone in brackets)")
    print(
        "| round | code | "
        + " | ".join(f"{c} ({rows[0][2][c + ' steps']} steps)" for c in cases)
        + " |"
    )
    print("|---|---|" + "---|" * len(cases))
    for r, name, res in rows:
        cells = [
            f"{res[c]:.3f}" + (f" ({res[c + ' solve']:.3f})" if c + " solve" in res else "")
            for c in cases
        ]
        print(f"| {r} | {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
