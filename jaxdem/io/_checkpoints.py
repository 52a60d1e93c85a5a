r"""Long batches that survive an interruption: checkpointed chunks (`run_chunks`).

`run_chunks` splits a flat batch of lanes into chunks of one size (the last one padded by
repeating its last lane, so one compiled function serves every chunk), places each chunk on a
1-D device mesh, runs it (`jaxdem._runtime.threads.run_blocks`), and copies the result to the
host.

With a `checkpoint` folder every finished chunk is written there at once (`chunk_00000.npz`,
written to a temporary name and renamed, so a killed process never leaves half a file), next
to a `manifest.json` holding a fingerprint of the whole batch (every input value, the static
settings, the chunk size and the jaxdem version). Run again with the same inputs, it reads the
chunks present and computes only the rest, so an interrupted sweep loses at most the chunk in
flight and ends with exactly the arrays of an uninterrupted run. A folder holding chunks of a
different batch is refused, never mixed in.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import re
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np

from .._runtime.cache import write_atomic
from .._runtime.threads import batch_sharding, chunk_layout, run_blocks
from ._files import OutputError, claim_folder, remove_owned

Array = jax.Array

MANIFEST = "manifest.json"


def fingerprint(flat: Sequence[np.ndarray], settings: Any) -> str:
    """A SHA-256 of every input value and the static settings (their `repr`)."""
    from .._version import __version__

    digest = hashlib.sha256()
    digest.update(f"jaxdem {__version__}\n{settings!r}\n".encode())
    for x in flat:
        x = np.ascontiguousarray(x)
        digest.update(f"{x.dtype.str}{x.shape}".encode())
        digest.update(x.tobytes())
    return digest.hexdigest()


class CheckpointError(OutputError):
    """A checkpoint folder that belongs to another batch (refused, never mixed in), or one that
    jaxdem did not create."""


#: The temporary files of `write_atomic` in a checkpoint folder: `NAME` + 8 characters + `.tmp`.
_TEMPORARY = r"[A-Za-z0-9_]{8}\.tmp"
_CHECKPOINT_FILE = re.compile(rf"(chunk_\d{{5}}\.npz|{re.escape(MANIFEST)})({_TEMPORARY})?")


class Checkpoint:
    """The chunk files of one batch in a folder (see the module docstring).

    The folder is jaxdem's own (`claim_folder`: created with its `OWNER_MARKER`); an existing
    folder without the marker is refused, never written into. A folder of the same batch is
    resumed; one of another batch is refused (`CheckpointError`), never mixed in nor deleted.
    `remove()` deletes only the files it wrote."""

    def __init__(self, folder: str | os.PathLike, key: str, n_chunks: int, size: int) -> None:
        self.folder = pathlib.Path(folder)
        try:
            fresh = claim_folder(self.folder, "checkpoint folder")
        except OutputError as err:
            raise CheckpointError(str(err)) from None
        manifest = self.folder / MANIFEST
        mine = {"key": key, "n_chunks": n_chunks, "chunk_size": size}
        if not fresh and manifest.exists():
            try:
                theirs = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                theirs = None
            if theirs != mine:
                raise CheckpointError(
                    f"the checkpoint folder {str(self.folder)!r} holds chunks of a different "
                    "run (other inputs, settings or chunk size); remove it or choose another "
                    "output"
                )
            return
        write_atomic(manifest, json.dumps(mine, indent=1).encode())

    def path(self, index: int) -> pathlib.Path:
        return self.folder / f"chunk_{index:05d}.npz"

    def done(self) -> list[int]:
        return [i for i in range(self._n_chunks()) if self.path(i).exists()]

    def _n_chunks(self) -> int:
        return json.loads((self.folder / MANIFEST).read_text(encoding="utf-8"))["n_chunks"]

    def load(self, index: int) -> dict[str, np.ndarray]:
        with np.load(self.path(index)) as data:
            return {name: data[name] for name in data.files}

    def save(self, index: int, arrays: dict[str, np.ndarray]) -> None:
        import io

        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        write_atomic(self.path(index), buffer.getvalue())

    def remove(self) -> list[str]:
        """Delete the chunk files and the manifest once the run's results are written, then the
        folder if jaxdem created it and nothing else is in it (`remove_owned`); returns the
        names of any files left there that jaxdem did not write."""
        return remove_checkpoint(self.folder)


def remove_checkpoint(folder: str | os.PathLike) -> list[str]:
    """Delete a `Checkpoint` folder's chunk files and manifest (and any temporary files of
    theirs), then the folder if jaxdem created it and nothing else is left; a folder without
    jaxdem's marker is not touched (`remove_owned`). Returns the names of the files left that
    jaxdem did not write."""
    return remove_owned(folder, lambda name: _CHECKPOINT_FILE.fullmatch(name) is not None)


def run_chunks(
    kernel: Callable[..., dict[str, Array]],
    flat: Sequence[np.ndarray],
    *,
    chunk_size: int | None,
    devices: Sequence[Any] | None = None,
    progress: bool = False,
    desc: str = "batch",
    checkpoint: str | os.PathLike | None = None,
    settings: Any = None,
) -> dict[str, np.ndarray]:
    """Run `kernel(*leaves) -> {name: array}` over the flat lanes `flat` (1-D host arrays of
    equal length) in chunks, and return every output concatenated over all lanes (numpy).

    `chunk_size` lanes per call (None: one chunk), sharded over `devices` (default all);
    `progress` shows a tqdm bar when there are several chunks; `checkpoint` names a folder
    that makes the run resumable (module docstring), `settings` the static configuration that
    belongs to its fingerprint.
    """
    n = len(flat[0])
    n_devices = batch_sharding(devices).mesh.size
    size, n_chunks = chunk_layout(n, chunk_size, n_devices)
    store = None
    if checkpoint is not None:
        key = fingerprint(flat, (desc, settings))
        store = Checkpoint(checkpoint, key, n_chunks, size)
    parts = run_blocks(
        kernel,
        lambda c: [x[c * size : (c + 1) * size] for x in flat],
        [min(size, n - c * size) for c in range(n_chunks)],
        devices=devices,
        progress=progress,
        desc=desc,
        store=store,
    )
    return {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
