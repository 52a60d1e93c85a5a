r"""Tomas' normal contact law, eqs. 2–13 (Jasevičius, Kačianauskas & Tomas 2009), for users.

The force functions take the coefficients of `ContactLaw` (SI from `contact_law(params)`, or
the internal units of `scaled_law`) and, where the law has options, a `jaxdem.TomasModel`.
Every branch is finite, with a finite gradient, for every input. The phases of a contact are
`RANGE`, `LOADING`, `YIELDING`, `UNLOADING`, `APART`; `normal_force` reads the phase off the
overlap and the history and returns the new history. docs/model.md §2–3 has the physics and
the decisions.
"""

from ._contact import APART as APART
from ._contact import LOADING as LOADING
from ._contact import PHASE_NAMES as PHASE_NAMES
from ._contact import RANGE as RANGE
from ._contact import SMALL_STRAIN_LIMIT as SMALL_STRAIN_LIMIT
from ._contact import UNLOADING as UNLOADING
from ._contact import YIELDING as YIELDING
from ._contact import ContactHistory as ContactHistory
from ._contact import ContactLaw as ContactLaw
from ._contact import adhesion_limit as adhesion_limit
from ._contact import advance_history as advance_history
from ._contact import contact_law as contact_law
from ._contact import contact_phase as contact_phase
from ._contact import detachment_adhesion as detachment_adhesion
from ._contact import detachment_overlap as detachment_overlap
from ._contact import elastic_plastic_force as elastic_plastic_force
from ._contact import hertz_force as hertz_force
from ._contact import inward_well as inward_well
from ._contact import jump_in_adhesion as jump_in_adhesion
from ._contact import loading_escape_bound as loading_escape_bound
from ._contact import loading_potential as loading_potential
from ._contact import loading_spring as loading_spring
from ._contact import normal_force as normal_force
from ._contact import phase_forces as phase_forces
from ._contact import potential_energy as potential_energy
from ._contact import range_adhesion as range_adhesion
from ._contact import range_potential as range_potential
from ._contact import reachable_overlap as reachable_overlap
from ._contact import scaled_law as scaled_law
from ._contact import tsuji_damping as tsuji_damping
from ._contact import turning_energy as turning_energy
from ._contact import unloading_force as unloading_force
from ._tomas import TomasModel as TomasModel
