r"""Input and output: units, grids, materials, tables, datasets, output files and checkpoints.

- `to_si`: a number or a quantity string ("0.3 um") in SI units (pint, lazily);
- `grid`, `Axis`, `parse_axis`: the axes of a sweep;
- `Material`, `material`, `load_material`, `read_material`, `limestone`, the presets: a material
  file (TOML) or preset as `jaxdem.Params`;
- `SweepTable` and the datasets (`to_dataset`, `write_netcdf`, `write_zarr`, `ZarrGrid`): a sweep's
  results as a table, an xarray dataset, NetCDF or Zarr;
- `atomic_output`, `claim_folder`, `OutputLock`, `OWNER_MARKER`: jaxdem writes only what it owns;
- `run_chunks`, `Checkpoint`: long batches that survive an interruption.
"""

from ._checkpoints import fingerprint as fingerprint
from ._checkpoints import remove_checkpoint as remove_checkpoint
from ._checkpoints import run_chunks as run_chunks
from ._datasets import INPUTS as INPUTS
from ._datasets import ZarrGrid as ZarrGrid
from ._datasets import block_shape as block_shape
from ._datasets import dataset_attrs as dataset_attrs
from ._datasets import grid_dataset as grid_dataset
from ._datasets import import_xarray as import_xarray
from ._datasets import import_zarr as import_zarr
from ._datasets import write_netcdf as write_netcdf
from ._datasets import write_zarr as write_zarr
from ._files import OWNER_MARKER as OWNER_MARKER
from ._files import OutputError as OutputError
from ._files import OutputLock as OutputLock
from ._files import atomic_output as atomic_output
from ._files import claim_folder as claim_folder
from ._files import is_owned as is_owned
from ._grids import Axis as Axis
from ._grids import grid as grid
from ._grids import parse_axis as parse_axis
from ._materials import MATERIAL_SOURCES as MATERIAL_SOURCES
from ._materials import Material as Material
from ._materials import limestone as limestone
from ._materials import load_material as load_material
from ._materials import load_preset as load_preset
from ._materials import material as material
from ._materials import preset_names as preset_names
from ._materials import read_material as read_material
from ._tables import SweepTable as SweepTable
from ._units import to_si as to_si
