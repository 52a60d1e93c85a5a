"""Regenerate the tables of targets in docs/benchmarks.md: every path a JAX user takes
(`bench_transforms.py`) and the batched loop against the XLA floor (`bench_floor.py`), each
ratio from timings taken side by side in this run.

    python scripts/benchmarks/targets.py                  # 2048 and 8192 impacts, 3 rounds
    python scripts/benchmarks/targets.py --sizes 2048 --rounds 1 --print   # quick, no rewrite
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import re
import sys

HERE = pathlib.Path(__file__).resolve().parent
PAGE = HERE.parents[1] / "docs" / "benchmarks.md"
sys.path.insert(0, str(HERE))

#: (path, its baseline, the target ratio, "≥" or "≤", what it says)
TARGETS = [
    (
        "jit(vmap)",
        "direct (1 thread)",
        0.8,
        ">=",
        "`jit(vmap(impact))` against `impact(p, v)`, one thread each",
    ),
    ("grad(alpha_d)", "jit", 4.0, "<=", "`grad` of the summed restitution w.r.t. α_d / forward"),
    ("grad(Params)", "jit", 12.0, "<=", "`grad` w.r.t. all of `Params` / forward"),
    ("jvp(alpha_d)", "jit", 3.0, "<=", "`jvp` in one direction / forward"),
    ("one grad", "one", 5.0, "<=", "one impact's `grad` / its forward"),
]
MODELS = ("elastic", "elastic-plastic")


def transform_table(sizes, rounds) -> str:
    import jax.numpy as jnp
    from bench_transforms import measure

    import jaxdem

    med = {(m, n): measure(jaxdem, m, n, jnp.float64, rounds) for m in MODELS for n in sizes}
    cols = [(m, n) for m in MODELS for n in sizes]
    head = "| target | " + " | ".join(f"{m}, {n}" for m, n in cols) + " |"
    lines = [head, "|---" * (len(cols) + 1) + "|"]
    for path, base, bound, sense, text in TARGETS:
        cells = []
        for key in cols:
            ratio = med[key][path] / med[key][base]
            if sense == ">=":
                ratio = med[key][base] / med[key][path]
            met = ratio >= bound if sense == ">=" else ratio <= bound
            cells.append(f"{ratio:.2f}× {'✓' if met else '**missed**'}")
        lines.append(
            f"| {text} {sense.replace('>=', '≥').replace('<=', '≤')} {bound:g}× | "
            + " | ".join(cells)
            + " |"
        )
    speeds = " · ".join(
        f"{m} {n}: direct {n / med[(m, n)]['direct']:.0f}/s (one thread "
        f"{n / med[(m, n)]['direct (1 thread)']:.0f}/s), jit(vmap) "
        f"{n / med[(m, n)]['jit(vmap)']:.0f}/s"
        for m, n in cols
    )
    command = f"`python scripts/benchmarks/bench_transforms.py --sizes {','.join(map(str, sizes))}`"
    return (
        "\n".join(lines)
        + f"\n\nImpacts per second: {speeds}. The direct call splits a large batch over the cores"
        " (host threads); a program inside a user's `jit` is one XLA computation, on one core, so"
        f" the target compares both at one thread, as the issue sets it. Command: {command}.\n"
    )


def floor_table(rounds) -> str:
    from bench_floor import measure

    best = measure(1024, rounds)
    lines = ["| float | XLA floor (ns per lane-iteration) | jaxdem | ratio (target ≤ 6×) |"]
    lines.append("|---|---|---|---|")
    for name in ("float64", "float32"):
        floor, ours = best[f"floor {name}"], best[f"jaxdem {name}"]
        met = "✓" if ours / floor <= 6 else "**missed**"
        lines.append(f"| {name} | {floor:.1f} | {ours:.1f} | {ours / floor:.1f}× {met} |")
    speedup = best["jaxdem float64"] / best["jaxdem float32"]
    met = "✓" if speedup >= 1.5 else "**missed**"
    return (
        "\n".join(lines)
        + f"\n\nfloat32 against float64: {speedup:.2f}× faster (target ≥ 1.5×) {met}. 1024 lanes"
        " in lockstep on one core; command: `python scripts/benchmarks/bench_floor.py`.\n"
    )


def replace(page: str, name: str, table: str) -> str:
    pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
    return pattern.sub(lambda m: m.group(1) + table + m.group(2), page)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2048,8192")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--print", action="store_true", help="print the tables, do not rewrite")
    args = ap.parse_args()
    os.environ.setdefault("JAXDEM_SMOKE", "0")
    import jax

    jax.config.update("jax_enable_x64", True)
    sizes = tuple(map(int, args.sizes.split(",")))
    machine = f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}"
    transforms = transform_table(sizes, args.rounds) + f"Machine: {machine}.\n"
    floor = floor_table(args.rounds)
    if args.print:
        print(transforms, floor, sep="\n")
        return
    page = PAGE.read_text(encoding="utf-8")
    page = replace(replace(page, "targets", transforms), "floor", floor)
    PAGE.write_text(page, encoding="utf-8")
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
