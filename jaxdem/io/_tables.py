r"""Tidy tables of impacts: one row per impact, every parameter and outcome a column."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..integrate import STATUS_NAMES
from ._files import atomic_output


class SweepTable(NamedTuple):
    """A tidy table: one row per impact, every parameter and every outcome as a column.

    `columns` maps a name to a 1-D numpy array: the `Params` fields (SI), `v0` (m/s), then
    `status` (1 detached, 2 stuck, -1 undecided), `stuck`, `restitution`, `max_overlap` (m),
    `detachment_overlap` (m), `yielded`, `contact_time` (s), `energy_damping` (J),
    `energy_plastic` (J), `energy_final` (J), `n_steps`. `meta` holds the static settings
    (model, options, adhesion scaling).
    """

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def to_xarray(self):
        """The table as a labelled `xarray.Dataset`: the swept inputs as dimensions with
        coordinates, one variable per outcome, units and settings as attributes
        (`jaxdem.io._datasets.to_dataset`; needs the `[io]` extra)."""
        from ._datasets import to_dataset

        return to_dataset(self)

    def write(self, path: str, overwrite: bool = False) -> None:
        """Write to `path` in the format its extension names: `.csv`, `.npz`, `.json`, `.nc`
        (NetCDF) or `.zarr` (a Zarr store, at once; `jaxdem.sweep_to_zarr` writes one chunk by
        chunk) — the last two a labelled dataset, `to_xarray`. An existing file is replaced
        only with `overwrite` (a Zarr store only if jaxdem wrote it,
        `jaxdem.io._datasets.prepare_store`); a file is written beside it and renamed over it,
        so a failed write leaves the old file whole."""
        lower = path.lower().rstrip("/")
        if lower.endswith(".zarr"):
            from ._datasets import to_dataset, write_zarr

            write_zarr(to_dataset(self), path, overwrite=overwrite)
            return
        writers = {
            ".nc": self._write_netcdf,
            ".csv": self.write_csv,
            ".npz": self.write_npz,
            ".json": self.write_json,
        }
        suffix = next((s for s in writers if lower.endswith(s)), None)
        if suffix is None:
            raise ValueError(
                f"table file must end in .csv, .npz, .json, .nc or .zarr, got {path!r}"
            )
        with atomic_output(path, overwrite) as tmp:
            writers[suffix](tmp)

    def _write_netcdf(self, path: str) -> None:
        from ._datasets import write_netcdf

        write_netcdf(self, path)

    def write_csv(self, path: str) -> None:
        """CSV with a header row; `status_name` and the settings in `meta` as extra columns."""
        names = list(self.columns)
        status = [STATUS_NAMES.get(int(s), str(int(s))) for s in self.columns["status"]]
        meta_keys = list(self.meta)
        with open(path, "w", encoding="utf-8") as f:
            f.write(",".join(names + ["status_name"] + meta_keys) + "\n")
            meta_vals = [str(self.meta[k]) for k in meta_keys]
            for i in range(len(self)):
                row = [_csv_value(self.columns[n][i]) for n in names]
                f.write(",".join(row + [status[i]] + meta_vals) + "\n")

    def write_npz(self, path: str) -> None:
        """NPZ with one array per column and the settings as 0-d string arrays."""
        meta = {f"meta_{k}": np.asarray(str(v)) for k, v in self.meta.items()}
        np.savez(path, **self.columns, **meta)

    def to_json(self) -> dict[str, Any]:
        """Columnar JSON-ready dict (NaN and inf become None)."""
        cols = {}
        for name, col in self.columns.items():
            if col.dtype == bool:
                cols[name] = [bool(x) for x in col]
            else:
                cols[name] = [_json_float(x) for x in col]
        return {**self.meta, "n_rows": len(self), "columns": cols}

    def write_json(self, path: str) -> None:
        import json

        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, allow_nan=False)


def _csv_value(x: Any) -> str:
    if isinstance(x, np.bool_ | bool):
        return "true" if x else "false"
    if isinstance(x, np.integer | int):
        return str(int(x))
    return repr(float(x))


def _json_float(x: Any) -> float | int | None:
    if isinstance(x, np.integer):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None
