r"""The integration machinery, for anyone integrating an impact (or another hybrid system)
directly: Gear's predictor–corrector for hybrid systems, the diffrax reference that integrates
the same system, and the adapter that makes a contact model such a system.

- `gear_solve(system, x0, v0, phase0, memory0, args, GearOptions(...)) -> GearSolution`;
- `diffrax_solve(system, ..., ReferenceOptions(...)) -> GearSolution`;
- `ImpactSystem(model)` and `setup(model, params, v0, steps)`, which returns the system, its
  `ImpactArgs` (the coefficients and the step count, traced), the SI `Scales` and the start of
  one impact;
- `HybridSystem`, the protocol both integrators integrate.
"""

from ._gear import GEAR_CORRECTOR as GEAR_CORRECTOR
from ._gear import GEAR_CORRECTOR_POSITION_ONLY as GEAR_CORRECTOR_POSITION_ONLY
from ._gear import GearOptions as GearOptions
from ._gear import GearSolution as GearSolution
from ._gear import HybridSystem as HybridSystem
from ._gear import SolveStatus as SolveStatus
from ._gear import gear_solve as gear_solve
from ._model import Scales as Scales
from ._reference import ReferenceOptions as ReferenceOptions
from ._reference import diffrax_solve as diffrax_solve
from ._system import ImpactArgs as ImpactArgs
from ._system import ImpactSetup as ImpactSetup
from ._system import ImpactSystem as ImpactSystem
from ._system import reference_options as reference_options
from ._system import reference_solve as reference_solve
from ._system import setup as setup
