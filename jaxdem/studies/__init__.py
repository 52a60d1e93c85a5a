r"""The studies built on one impact: the impact itself, sweeps, the critical sticking velocity,
calibration and fitting, and the comparison of laws.

- `impact(params, v0, model=...) -> Outcome`: one impact or a batch of them (`_impact`, the
  front end; `_lane_solve`, the solve of a batch as lanes; `_outcome`, the `Outcome` and its
  marks);
- `sweep`, `sweep_to_zarr`: outcomes over a grid of parameters;
- `critical_sticking_velocity`: $v_{cs}$ by bracketing and bisection on the outcome;
- `calibrate_damping`, `fit_restitution_curve`, `sensitivities`, ...: parameters from restitution
  data (Newton, Levenberg–Marquardt, through the integrator's derivatives: `_sensitivity`,
  `_calibrate`, `_curve_fit`, `_surface_energy`); `fit_friction`: $\mu$ from a tangential
  restitution curve $e_t(\theta)$ of the oblique impact (`_oblique_fit`);
- `compare_laws`: one impact under every contact law.
"""

from ._calibrate import ALPHA_MAX as ALPHA_MAX
from ._calibrate import CALIBRATION_STEPS as CALIBRATION_STEPS
from ._calibrate import DampingFit as DampingFit
from ._calibrate import calibrate_damping as calibrate_damping
from ._calibrate import restitution_range as restitution_range
from ._compare import COMPARE_STEPS_PER_CONTACT as COMPARE_STEPS_PER_CONTACT
from ._compare import LAWS as LAWS
from ._compare import LawComparison as LawComparison
from ._compare import compare_laws as compare_laws
from ._compare import comparison_table as comparison_table
from ._curve_fit import FITTABLE as FITTABLE
from ._curve_fit import CurveFit as CurveFit
from ._curve_fit import fit_restitution_curve as fit_restitution_curve
from ._curve_fit import law_parameters as law_parameters
from ._impact import DEFAULT_STEPS_PER_CONTACT as DEFAULT_STEPS_PER_CONTACT
from ._impact import impact as impact
from ._lane_solve import ImpactConfig as ImpactConfig
from ._oblique import ObliqueOutcome as ObliqueOutcome
from ._oblique import check_oblique_solver as check_oblique_solver
from ._oblique import oblique_impact as oblique_impact
from ._oblique import oblique_impact_components as oblique_impact_components
from ._oblique_fit import OBLIQUE_FITTABLE as OBLIQUE_FITTABLE
from ._oblique_fit import FrictionFit as FrictionFit
from ._oblique_fit import fit_friction as fit_friction
from ._oblique_fit import friction_start as friction_start
from ._oblique_pair import ObliquePairOutcome as ObliquePairOutcome
from ._oblique_pair import oblique_impact_pair as oblique_impact_pair
from ._oblique_vcs import ObliqueCriticalVelocity as ObliqueCriticalVelocity
from ._oblique_vcs import (
    oblique_critical_sticking_velocity as oblique_critical_sticking_velocity,
)
from ._outcome import DETACHED as DETACHED
from ._outcome import ENERGY_TOLERANCE as ENERGY_TOLERANCE
from ._outcome import OUTCOME_FIELDS as OUTCOME_FIELDS
from ._outcome import STATUS_NAMES as STATUS_NAMES
from ._outcome import STUCK as STUCK
from ._outcome import UNDECIDED as UNDECIDED
from ._outcome import Invalid as Invalid
from ._outcome import Outcome as Outcome
from ._outcome import Trajectory as Trajectory
from ._outcome import invalid_reasons as invalid_reasons
from ._sensitivity import Sensitivity as Sensitivity
from ._sensitivity import critical_velocity_sensitivity as critical_velocity_sensitivity
from ._sensitivity import sensitivities as sensitivities
from ._surface_energy import SurfaceEnergyFit as SurfaceEnergyFit
from ._surface_energy import calibrate_surface_energy as calibrate_surface_energy
from ._sweep import check_size as check_size
from ._sweep import sweep as sweep
from ._sweep import sweep_size as sweep_size
from ._sweep import sweep_to_zarr as sweep_to_zarr
from ._vcs import VCS_STEPS_PER_CONTACT as VCS_STEPS_PER_CONTACT
from ._vcs import CriticalVelocity as CriticalVelocity
from ._vcs import VcsStatus as VcsStatus
from ._vcs import critical_sticking_velocity as critical_sticking_velocity
from ._vcs import sticking_velocity_estimate as sticking_velocity_estimate
from ._vcs import vcs_status_name as vcs_status_name
