r"""The integration machinery, for anyone integrating an impact (or another hybrid system)
directly: Gear's predictor–corrector for hybrid systems, the diffrax reference that integrates
the same system, and the adapter that makes a contact model such a system.

- `gear_solve(system, x0, v0, phase0, memory0, args, GearOptions(...)) -> GearSolution`;
- `diffrax_solve(system, ..., ReferenceOptions(...)) -> GearSolution`;
- `ImpactSystem(model)` and `setup(model, params, v0, steps)`, which returns the system, its
  `ImpactArgs` (the coefficients and the step count, traced), the SI `Scales` and the start of
  one impact;
- `HybridSystem`, the protocol both integrators integrate;
- `turning_point(model, phase, x, v, memory, coeffs, x_end)`, where a contact found stuck while
  still loading turns (or the equilibrium it creeps to): `Outcome.max_overlap` of such an impact.
"""

from ..contact import Scales as Scales
from ._batch import gear_solve_batch as gear_solve_batch
from ._gear import gear_solve as gear_solve
from ._lanes import lane_function as lane_function
from ._oblique import solve_oblique as solve_oblique
from ._oblique_field import FREE as FREE
from ._oblique_field import MODE_NAMES as MODE_NAMES
from ._oblique_field import SLIP as SLIP
from ._oblique_field import STICK as STICK
from ._oblique_field import ObliqueCoefficients as ObliqueCoefficients
from ._oblique_field import ObliqueEnd as ObliqueEnd
from ._oblique_gear import solve_oblique_gear as solve_oblique_gear
from ._scheme import GEAR_CORRECTOR as GEAR_CORRECTOR
from ._scheme import GEAR_CORRECTOR_POSITION_ONLY as GEAR_CORRECTOR_POSITION_ONLY
from ._scheme import GearOptions as GearOptions
from ._scheme import GearSolution as GearSolution
from ._scheme import HybridSystem as HybridSystem
from ._scheme import SolveStatus as SolveStatus
from ._system import STATUS_NAMES as STATUS_NAMES
from ._system import ImpactArgs as ImpactArgs
from ._system import ImpactSetup as ImpactSetup
from ._system import ImpactSystem as ImpactSystem
from ._system import Status as Status
from ._system import reference_options as reference_options
from ._system import reference_solve as reference_solve
from ._system import setup as setup
from ._turn import turning_point as turning_point

__all__ = [name for name in dir() if not name.startswith("_")] + [
    "ReferenceOptions",
    "diffrax_solve",
]


def __getattr__(name: str):
    """The diffrax reference (`ReferenceOptions`, `diffrax_solve`) is imported on first use:
    diffrax and optimistix take a third of a second to import."""
    if name in ("ReferenceOptions", "diffrax_solve"):
        from . import _reference

        return getattr(_reference, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
