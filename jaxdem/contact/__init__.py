r"""Tomas' normal contact law, eqs. 2–13 (Jasevičius, Kačianauskas & Tomas 2009), for users.

The force functions take the coefficients of `ContactLaw` (SI from `contact_law(params)`, or
the internal units of `scaled_law`) and, where the law has options, its `TomasOptions`
(`TomasModel.law_options`; a `jaxdem.TomasModel` itself, which has the same option fields,
works as well).
Every branch is finite, with a finite gradient, for every input. The phases of a contact are
`RANGE`, `LOADING`, `YIELDING`, `UNLOADING`, `APART`; `normal_force` reads the phase off the
overlap and the history and returns the new history. docs/model.md §2–3 has the physics and
the decisions.
"""

from ._dmt import DMTModel as DMTModel
from ._jkr import JKRModel as JKRModel
from ._jkr import jkr_force as jkr_force
from ._jkr import jkr_potential as jkr_potential
from ._model import ContactModel as ContactModel
from ._model import Scales as Scales
from ._model import make_model as make_model
from ._model import model_names as model_names
from ._model import register_model as register_model
from ._model import resolve_model as resolve_model
from ._tangential import TANGENTIAL_LAWS as TANGENTIAL_LAWS
from ._tangential import TangentialLaw as TangentialLaw
from ._tangential import adhesive_limit as adhesive_limit
from ._tangential import coulomb_limit as coulomb_limit
from ._tangential import dmt_pull_off as dmt_pull_off
from ._tangential import effective_shear_modulus as effective_shear_modulus
from ._tangential import hertz_contact_radius as hertz_contact_radius
from ._tangential import jkr_pull_off as jkr_pull_off
from ._tangential import mindlin_stiffness as mindlin_stiffness
from ._tangential import normal_effective_modulus as normal_effective_modulus
from ._tangential import radius_rate as radius_rate
from ._tangential import shear_modulus as shear_modulus
from ._tangential import tangential_force_rate as tangential_force_rate
from ._tangential import tangential_law as tangential_law
from ._thornton_ning import ThorntonNingModel as ThorntonNingModel
from ._tomas import TomasModel as TomasModel
from ._tomas_energy import damped_reach as damped_reach
from ._tomas_energy import inward_well as inward_well
from ._tomas_energy import loading_escape_bound as loading_escape_bound
from ._tomas_energy import loading_potential as loading_potential
from ._tomas_energy import potential_energy as potential_energy
from ._tomas_energy import range_potential as range_potential
from ._tomas_energy import reachable_overlap as reachable_overlap
from ._tomas_energy import turning_energy as turning_energy
from ._tomas_law import APART as APART
from ._tomas_law import LOADING as LOADING
from ._tomas_law import PHASE_NAMES as PHASE_NAMES
from ._tomas_law import RANGE as RANGE
from ._tomas_law import SMALL_STRAIN_LIMIT as SMALL_STRAIN_LIMIT
from ._tomas_law import UNLOADING as UNLOADING
from ._tomas_law import YIELDING as YIELDING
from ._tomas_law import ContactHistory as ContactHistory
from ._tomas_law import ContactLaw as ContactLaw
from ._tomas_law import TomasOptions as TomasOptions
from ._tomas_law import adhesion_limit as adhesion_limit
from ._tomas_law import advance_history as advance_history
from ._tomas_law import contact_law as contact_law
from ._tomas_law import contact_phase as contact_phase
from ._tomas_law import detachment_adhesion as detachment_adhesion
from ._tomas_law import detachment_overlap as detachment_overlap
from ._tomas_law import elastic_plastic_force as elastic_plastic_force
from ._tomas_law import hertz_force as hertz_force
from ._tomas_law import jump_in_adhesion as jump_in_adhesion
from ._tomas_law import loading_spring as loading_spring
from ._tomas_law import normal_force as normal_force
from ._tomas_law import phase_forces as phase_forces
from ._tomas_law import range_adhesion as range_adhesion
from ._tomas_law import scaled_law as scaled_law
from ._tomas_law import tsuji_damping as tsuji_damping
from ._tomas_law import unloading_force as unloading_force
