"""Benchmark (not a test): a new process's call, with the caches warm, traces kept or not.

    python scripts/benchmarks/bench_warm_start.py               # 3 rounds
    python scripts/benchmarks/bench_warm_start.py --rounds 5

Each task runs in a fresh Python process, as a user's second command does: a lone
`jaxdem impact`, a `jaxdem calibrate`, and the Fig. 5 data set (`scripts/examples/fig5.py`, 2 models ×
4 α_d × 64 radii). All share one compilation-cache folder (a temporary one, filled by a first,
untimed run of each setting), so XLA never compiles in a timed run; what differs is whether the
traced programs are kept on disk too (`jaxdem._runtime.traces`; `JAXDEM_TRACE_CACHE=off` for
"traced").
`import jax` alone, the floor of any jaxdem command, is timed in the same rounds. Settings
alternate within each round: the machine is shared and noisy, so compare within a round.

With `--against-path DIR` the two settings are instead this environment and the same with DIR
put first on `PYTHONPATH`, both with traces read from disk: e.g. another release of a
dependency, `pip install --no-deps --target DIR ml_dtypes==0.7.0` (README "Benchmarks": that
release spends ~0.7 s of every `import jax`).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]

CLI = [sys.executable, "-c", "from jaxdem.cli._main import main; main()"]  # the `jaxdem` command
TASKS = {
    "import jax": [sys.executable, "-c", "import jax"],
    "jaxdem impact": [*CLI, "impact", "--v0", "{v0}"],
    "jaxdem calibrate": [*CLI, "calibrate", "--target-restitution", "{e}"],
    "Fig. 5 data": [
        sys.executable,
        str(ROOT / "scripts" / "examples" / "fig5.py"),
        "--out",
        "{out}",
        "--data",
        "",
    ],
}


def run(task: str, cache: str, traces: bool, k: int, out: str, path: str | None = None) -> float:
    env = {**os.environ, "JAXDEM_CACHE_DIR": cache}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    if not traces:
        env["JAXDEM_TRACE_CACHE"] = "off"
    if path is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [path, env.get("PYTHONPATH")]))
    # Other values each time (a new impact velocity, a new target): the same programs.
    args = [a.format(v0=0.6 + 0.1 * k, e=0.30 + 0.01 * k, out=out) for a in TASKS[task]]
    t = time.perf_counter()
    proc = subprocess.run(
        args, env=env, capture_output=True, text=True, cwd=pathlib.Path(out).parent
    )
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"{task}: {proc.stderr}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--against-path",
        metavar="DIR",
        help="compare with DIR first on PYTHONPATH (traces read from disk) instead of traces off",
    )
    args = parser.parse_args()
    if args.against_path is not None and not pathlib.Path(args.against_path).is_dir():
        raise SystemExit(f"--against-path: no folder {args.against_path}")
    # A setting: (its column, traces kept, a folder first on PYTHONPATH or None); the first is
    # the baseline.
    if args.against_path is None:
        settings = [("traced in the process", False, None), ("traces read from disk", True, None)]
    else:
        settings = [
            (f"{args.against_path} first on PYTHONPATH", True, args.against_path),
            ("this environment", True, None),
        ]
    with tempfile.TemporaryDirectory() as tmp:
        cache, out = str(pathlib.Path(tmp) / "cache"), str(pathlib.Path(tmp) / "fig5.png")
        for task in TASKS:  # fill the caches (untimed)
            for _, traces, path in settings:
                run(task, cache, traces, 0, out, path)
        times: dict[tuple[str, int], list[float]] = {}
        for r in range(args.rounds):
            for task in TASKS:
                order = (0, 1) if r % 2 == 0 else (1, 0)
                for i in order:
                    _, traces, path = settings[i]
                    if task == "import jax" and not traces:
                        continue
                    wall = run(task, cache, traces, r + 1, out, path)
                    times.setdefault((task, i), []).append(wall)
    print(f"wall s of a new process, caches warm, {args.rounds} rounds (min-max)")
    print(f"| task | {settings[0][0]} | {settings[1][0]} |")
    print("|---|---|---|")

    def span(xs: list[float]) -> str:
        return f"{min(xs):.2f}-{max(xs):.2f}"

    for task in TASKS:
        cells = [span(times[(task, i)]) if (task, i) in times else "-" for i in (0, 1)]
        print(f"| {task} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
