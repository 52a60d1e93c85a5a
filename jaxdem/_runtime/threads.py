r"""Host threads, padding and sharding of a concrete batch, and the block loop over them.

**Host threads.** XLA:CPU runs a Gear solve on one core: its loop is a sequence of kernels,
one after another. On the CPU with one device, a large concrete batch is therefore split into
`threads_for(n)` interleaved parts (lane `i` in part `i mod parts`, so that each part gets a
like mix of impacts), one compiled call per part, run at once from host threads
(`run_parts`; XLA runs calls from different threads side by side), and put back in order.
Every lane's solve is independent of the others in its batch, so the outcome is the same. A
batch is split only where each part gets at least `THREAD_MIN_LANES` lanes (a short last
block of `run_blocks` then gets at most one part per lane); `JAXDEM_THREADS` sets the most
threads (1: one), otherwise the cores this process may run on (`cpu_cores`). A batch started
from any thread but the main one, or under a JAX setting changed in this thread only, runs in
one call (`host_threads`).

**Lane buckets** (`lane_bucket`): batches are padded (`pad`, repeating the last lane) to a few
sizes, so that one compiled program serves batches of similar sizes.

`run_blocks` runs a kernel over blocks of lanes, each on a 1-D device mesh (`batch_sharding`,
`shard_batch`) and split over host threads, handing each finished block to a store (a
checkpoint, `jaxdem.io`) with a progress bar (`tqdm`, imported lazily).

Nothing here knows any physics; the numerical kernels import nothing from here.
"""

from __future__ import annotations

import functools
import os
import pathlib
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import config

Array = jax.Array

#: Batch axis name of the device mesh.
BATCH_AXIS = "batch"

#: A batch is split over host threads only where each part gets at least this many lanes:
#: below it a Gear step costs little more for more lanes, and a second thread gains little
#: (`scripts/benchmarks/bench_threads.py`).
THREAD_MIN_LANES = 128


def host_threads() -> int:
    """The number of host threads a concrete batch may be split over: `configure(threads=...)`
    or `JAXDEM_THREADS` if set (a whole number >= 1; 1 runs every batch in one call; read by
    `jaxdem._runtime.config`), else the CPU cores this process may run on (`cpu_cores`). It is 1:

    - where JAX's default backend is not the CPU, or it has several devices (a batch is
      sharded over them instead);
    - in any thread but the main one: a caller that runs jaxdem from threads spreads the work
      itself, as `jaxdem.paper.fig5_data` does;
    - where a JAX setting is changed in this thread only (`with jax.enable_x64(...)`,
      `jax.default_device(...)`, ...): such a setting is thread-local, and the parts' threads
      would run without it.
    """
    threads = config.threads() or cpu_cores()
    if threads == 1 or threading.current_thread() is not threading.main_thread():
        return 1
    if jax.default_backend() != "cpu" or jax.device_count() != 1 or _local_jax_settings():
        return 1
    return threads


@functools.cache
def cpu_cores() -> int:
    """The CPU cores this process may run on: its CPU affinity, capped by a cgroup v2 CPU
    quota (`/sys/fs/cgroup/cpu.max`, a container's `--cpus`), at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cores = os.cpu_count() or 1
    try:
        quota, period = pathlib.Path("/sys/fs/cgroup/cpu.max").read_text().split()[:2]
        if quota != "max":
            cores = min(cores, max(1, -(-int(quota) // int(period))))
    except (OSError, ValueError):
        pass
    return max(1, cores)


def _local_jax_settings() -> bool:
    """Whether a JAX setting is changed in this thread only (a context manager such as
    `jax.enable_x64`); True where JAX's settings cannot be read so (then nothing is split)."""
    try:
        from jax._src import config as jax_config

        holders = jax.config._value_holders.values()
        return any(h.value != h.get_global() for h in holders if isinstance(h, jax_config.State))
    except Exception:  # pragma: no cover - another JAX's internals
        return True


def threads_for(n: int) -> int:
    """How many parts a concrete batch of `n` lanes runs in: 1 below `2 * THREAD_MIN_LANES`
    (nothing else is looked at), else `host_threads`, at most one per `THREAD_MIN_LANES`
    lanes."""
    n = int(n)
    if n < 2 * THREAD_MIN_LANES:
        return 1
    return max(1, min(host_threads(), n // THREAD_MIN_LANES))


def run_parts(fun: Callable[[Any], Any], parts: Sequence[Any]) -> list[Any]:
    """`[fun(p) for p in parts]`, the parts run at once from host threads, each call dispatched
    and finished (`block_until_ready`) in its own thread; an error in any part is raised here.
    One part alone is a plain call here."""
    if len(parts) == 1:
        return [fun(parts[0])]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(parts), thread_name_prefix="jaxdem-part") as pool:
        return list(pool.map(lambda part: jax.block_until_ready(fun(part)), parts))


def batch_sharding(devices: Sequence[Any] | None = None) -> NamedSharding:
    """A `NamedSharding` that splits axis 0 over a 1-D mesh of `devices` (default: all devices
    of every process, `jax.devices()`)."""
    devices = list(jax.devices() if devices is None else devices)
    return NamedSharding(Mesh(np.array(devices), (BATCH_AXIS,)), PartitionSpec(BATCH_AXIS))


def shard_batch(x: Any, sharding: NamedSharding) -> Array:
    """Place the host array `x` (same value on every process; axis 0 divisible by the number of
    devices) as a global array split along axis 0. Works across hosts: each process supplies
    only the shards of its own devices."""
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])


def to_host(x: Array) -> np.ndarray:
    """The full value of a (possibly multi-host) global array as numpy, on every process."""
    if getattr(x, "is_fully_addressable", True):
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def flat_inputs(leaves: Sequence[Any]) -> tuple[list[np.ndarray], tuple]:
    """Host float copies of `leaves` (e.g. every field of a `Params` and v0), broadcast
    together and flattened to lanes, and their broadcast shape."""
    dtype = jax.dtypes.canonicalize_dtype(np.float64)
    arrays = [np.asarray(x, dtype=dtype) for x in leaves]
    shape = np.broadcast_shapes(*(x.shape for x in arrays))
    return [np.broadcast_to(x, shape).reshape(-1) for x in arrays], shape


def pad(x: np.ndarray, size: int) -> np.ndarray:
    """Pad axis 0 to `size` by repeating the last row (a valid lane, discarded afterwards)."""
    if len(x) == size:
        return x
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)])


#: Batches up to this many lanes run in a few sizes (`lane_bucket`); larger ones as they are.
BUCKET_LIMIT = 1024
#: ... the next power of four up to this size, then the next multiple of it.
BUCKET_STEP = 64


def lane_bucket(n: int, multiple: int = 1) -> int:
    """The number of lanes a batch of `n` runs in: the next power of four up to `BUCKET_STEP`
    (64: 4, 16 or 64 lanes), then the next multiple of 64 up to `BUCKET_LIMIT` (1024), then `n`
    itself; rounded up to a multiple of `multiple` (the device count); 0 for an empty batch.

    A compiled solve is specialised to its number of lanes; padding to a few sizes (with copies
    of a real lane, discarded afterwards) lets one compiled program serve every batch of 2 to 4
    impacts, of 5 to 16, of 17 to 64, ..., of 577 to 640, in a session and in the persistent
    compilation cache (a compilation takes seconds, a small batch's run milliseconds). A batch
    runs in lockstep until its slowest lane ends, and a copy of a lane ends with it (but for a
    few iterations waiting behind the real lanes for the landing buffer), so the padding costs
    mainly per-lane arithmetic: at most four times the lanes of a batch of up to 64 (where a
    step costs little more for more lanes), fewer than 64 lanes more above.
    """
    n = int(n)
    if n <= 0:
        return 0
    if n <= BUCKET_STEP:
        lanes = 4 ** -(-(n - 1).bit_length() // 2)
    elif n <= BUCKET_LIMIT:
        lanes = -(-n // BUCKET_STEP) * BUCKET_STEP
    else:
        lanes = n
    return -(-lanes // multiple) * multiple


def interleave(parts: Sequence[dict[str, np.ndarray]], n: int) -> dict[str, np.ndarray]:
    """The `n` lanes of a batch from its interleaved `parts` (lane `i` is lane `i // len(parts)`
    of part `i % len(parts)`; a part's lanes beyond its share are padding, dropped)."""
    count = len(parts)
    out = {}
    for name in parts[0]:
        first = parts[0][name]
        whole = np.empty((n,) + first.shape[1:], first.dtype)
        for i, p in enumerate(parts):
            whole[i::count] = p[name][: len(range(i, n, count))]
        out[name] = whole
    return out


def chunk_layout(n: int, chunk_size: int | None, n_devices: int) -> tuple[int, int]:
    """(lanes per chunk, number of chunks); the chunk is a multiple of the device count."""
    size = n if chunk_size is None else min(int(chunk_size), n)
    size = -(-size // n_devices) * n_devices
    return size, -(-n // size)


def progress_bar(total: int, enabled: bool, desc: str, initial: int = 0):
    """A tqdm bar on stderr (first host only), or None when off or for a single chunk."""
    if not enabled or total <= 1 or jax.process_index() != 0:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency, but stay usable without it
        return None
    return tqdm(total=total, initial=initial, desc=desc, unit="chunk")


def _run_block(kernel, leaves: list, k: int, n_parts: int, size: int, sharding) -> dict:
    """One block of `run_blocks`: its `k` lanes in `n_parts` interleaved parts (fewer for a
    block of fewer lanes: no part is empty) of `size` (padded) lanes, one kernel call each,
    the parts at once from host threads (`run_parts`)."""
    n_parts = min(n_parts, k)

    def part(i: int) -> dict:
        return kernel(*[shard_batch(pad(x[i::n_parts], size), sharding) for x in leaves])

    if n_parts == 1:
        return {name: to_host(v)[:k] for name, v in part(0).items()}
    outs = run_parts(part, range(n_parts))
    return interleave([{name: to_host(v) for name, v in o.items()} for o in outs], k)


def run_blocks(
    kernel: Callable[..., dict[str, Array]],
    leaves_of: Callable[[int], Sequence[np.ndarray]],
    sizes: Sequence[int],
    *,
    devices: Sequence[Any] | None = None,
    progress: bool = False,
    desc: str = "batch",
    store: Any = None,
    keep: bool = True,
) -> list[dict[str, np.ndarray]]:
    """Run `kernel` over blocks of lanes, `sizes[c]` lanes in block `c`, whose host inputs are
    `leaves_of(c)`; each block is padded to the largest (to its `lane_bucket`, a multiple of
    the device count), so one compiled function serves them all, and other batches of a
    similar size. On the CPU with one device a block runs in `threads_for` interleaved parts
    (each padded so), at once from host threads (module docstring).

    `store` (a `Checkpoint`, or anything with its `done()`, `load(c)` and `save(c, part)`)
    receives every finished block at once and supplies the blocks an earlier run finished;
    `keep=False` keeps no results in memory (they are only in `store`) and returns [].
    """
    sharding = batch_sharding(devices)
    n_devices = sharding.mesh.size
    # One device: each block in interleaved parts run from host threads (module docstring).
    n_parts = threads_for(max(sizes)) if n_devices == 1 else 1
    size = lane_bucket(-(-max(sizes) // n_parts), n_devices)
    done: set[int] = set() if store is None else set(store.done())
    if done and jax.process_index() == 0:
        sys.stderr.write(
            f"jaxdem: resuming {desc} from {str(store.folder)!r}: {len(done)} of {len(sizes)} "
            "chunks already done\n"
        )
    bar = progress_bar(len(sizes), progress, desc, initial=len(done))
    parts: list[dict[str, np.ndarray]] = []
    for c, k in enumerate(sizes):
        if c in done:
            if keep:
                parts.append(store.load(c))
            continue
        part = _run_block(kernel, [np.asarray(x) for x in leaves_of(c)], k, n_parts, size, sharding)
        if store is not None and jax.process_index() == 0:
            store.save(c, part)
        if keep:
            parts.append(part)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return parts
