"""jaxdem: a differentiable JAX simulator of the normal impact of adhesive micro-particles.

The contact model of Jasevičius, Kačianauskas & Tomas (2009), "Simulation of sticking of
adhesive particles under normal impact": Hertz elasticity, Tsuji damping, van der Waals jump-in
adhesion, Tomas' elastic-plastic contact with history-dependent adhesion, and detachment,
integrated by Gear's 5th-order predictor–corrector.

Data flows one way: parameters (`Params`, `limestone`) → force law (`jaxdem.contact`) →
integrator (`gear_solve`) → outcome (`impact`) → sweeps and calibration → figures.
"""

import importlib.metadata

from . import _contact as contact  # noqa: F401
from ._calibrate import CurveFit as CurveFit
from ._calibrate import DampingFit as DampingFit
from ._calibrate import Sensitivity as Sensitivity
from ._calibrate import calibrate_damping as calibrate_damping
from ._calibrate import critical_velocity_sensitivity as critical_velocity_sensitivity
from ._calibrate import fit_restitution_curve as fit_restitution_curve
from ._calibrate import sensitivities as sensitivities
from ._chunks import batch_sharding as batch_sharding
from ._chunks import shard_batch as shard_batch
from ._contact import ContactHistory as ContactHistory
from ._contact import ContactLaw as ContactLaw
from ._contact import ContactModel as ContactModel
from ._contact import contact_law as contact_law
from ._contact import normal_force as normal_force
from ._gear import GEAR_CORRECTOR as GEAR_CORRECTOR
from ._gear import GearOptions as GearOptions
from ._gear import GearSolution as GearSolution
from ._gear import gear_solve as gear_solve
from ._impact import DEFAULT_STEPS_PER_CONTACT as DEFAULT_STEPS_PER_CONTACT
from ._impact import DETACHED as DETACHED
from ._impact import STUCK as STUCK
from ._impact import UNDECIDED as UNDECIDED
from ._impact import ImpactSystem as ImpactSystem
from ._impact import Outcome as Outcome
from ._impact import Trajectory as Trajectory
from ._impact import impact as impact
from ._params import Params as Params
from ._params import check_params as check_params
from ._params import contact_velocity as contact_velocity
from ._params import damping_from_restitution as damping_from_restitution
from ._params import effective_mass as effective_mass
from ._params import effective_modulus as effective_modulus
from ._params import hertz_contact_time as hertz_contact_time
from ._params import hertz_stiffness as hertz_stiffness
from ._params import limestone as limestone
from ._params import plastic_stiffness as plastic_stiffness
from ._params import restitution_from_damping as restitution_from_damping
from ._params import sphere_on_wall as sphere_on_wall
from ._params import sphere_pair as sphere_pair
from ._params import yield_overlap as yield_overlap
from ._reference import diffrax_solve as diffrax_solve
from ._sweep import R_REF as R_REF
from ._sweep import VCS_STATUS_NAMES as VCS_STATUS_NAMES
from ._sweep import CriticalVelocity as CriticalVelocity
from ._sweep import SweepTable as SweepTable
from ._sweep import critical_sticking_velocity as critical_sticking_velocity
from ._sweep import grid as grid
from ._sweep import lockstep_bisection as lockstep_bisection
from ._sweep import parse_range as parse_range
from ._sweep import scale_adhesion as scale_adhesion
from ._sweep import sticking_velocity_estimate as sticking_velocity_estimate
from ._sweep import sweep as sweep

try:
    __version__ = importlib.metadata.version("jaxdem")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0"

__all__ = [name for name in dir() if not name.startswith("_") and name != "importlib"]
