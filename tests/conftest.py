"""Test configuration: float64 by default (float32 is tested explicitly where it matters).

Importing jaxdem changes nothing of the process, so the suite opts in as a user's program does,
with `jaxdem.configure` before its first computation: compiled XLA programs (and jaxdem's
traced programs) are cached on disk under `.pytest_cache/jax` for the session, and for the
notebook kernels and command-line children the tests start (which inherit the variables below
and call `configure` themselves), so a program compiled once is not compiled again by another
process; XLA:CPU's small-loop kernels are on, as for every user of `configure()`.
"""

import os
import pathlib

import jax

import jaxdem

# XLA:CPU's elemental emitters (`jaxdem._runtime.xla`): a third less compilation, the suite's
# main cost; asked for here and inherited by the notebooks' kernels and the CLI children.
# `test_cache.py` checks that XLA's default emitters give the same numbers.
os.environ.setdefault("JAXDEM_XLA_EMITTERS", "elemental")

_CACHE = pathlib.Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
jax.config.update("jax_enable_x64", True)
jaxdem.configure(cache_dir=os.environ["JAX_COMPILATION_CACHE_DIR"])


#: Modules with expensive module-scoped fixtures: each runs on one worker (`pytest -n 2
#: --dist loadgroup`), so its fixtures are computed once. The tests of every other module are
#: spread over the workers one by one (their fixtures, if any, are cheap).
GROUPED_MODULES = {
    "test_reference",
    "test_reproduce",
    "test_calibrate",
    "test_impact",
    "test_sweep",
    "test_contact_model",
    "test_chung_ooi_report",
    "test_oblique",
    "test_oblique_fit",
    "test_oblique_adhesion",
    "test_oblique_gear",
    # its derivatives of one impact share traces that only this process's memory holds (the
    # transformations' own: jvp, grad, vmap of `jaxdem.impact`): 124 s on one worker, ~250 s
    # of both workers' time when split
    "test_transforms",
}


#: Tests elsewhere that compile the same programs as one of those modules (the same curve fit,
#: the same batch of impacts): they run on its worker, after it (a group runs in collection
#: order, modules alphabetically), and find its compiled programs in memory, or in the disk
#: cache for a notebook's kernel.
SHARED_PROGRAMS = {
    "test_fit_recovers_known_parameters": "test_calibrate",
    "test_notebook_runs[calibration.ipynb]": "test_calibrate",
    # The comparison notebook's smoke run: the laws and grid of the `compare` command's test.
    "test_compare_cli": "compare",
    "test_notebook_runs[compare_laws.ipynb]": "compare",
}


#: The deep cross-checks, run by `python -m pytest -m slow` (README, "Tests") and not by the
#: default command: each compiles a program of its own that nothing else in the suite needs,
#: for a property the default run also checks more cheaply (named beside it). Together they
#: are about a third of a cold run's compilation.
SLOW = {
    # jax.hessian (jacfwd of jacrev) of the tangent loop; first-order jvp, grad and vmap(grad)
    # against the same closed form: test_forward_and_reverse_derivatives_are_antypov_elliott
    "test_second_derivatives_are_antypov_elliott",
    # the curve fit in float32; float32 outcomes and decisions: test_impact, test_properties,
    # test_thornton_ning, test_jkr_dmt_robust, test_oblique, test_transforms
    "test_curve_fit_in_float32",
    # sensitivities() against central differences; jax.grad of the same impact against them:
    # test_impact.py::test_grad_of_restitution_matches_central_difference
    "test_gradients_of_restitution_and_max_overlap_match_central_differences",
    # Thornton-Ning's force criterion at v_cs, both solvers; the displacement criterion there:
    # [displacement]; JKR's force criterion, both solvers: test_jkr_dmt_robust
    "test_gear_and_diffrax_agree_at_the_threshold[force]",
    # ... and its displacement criterion (~20 s: the reference's Thornton-Ning program of its
    # own); both solvers at 1.0001-1.003 v_cs: JKR, both criteria, test_jkr_dmt_robust; Gear
    # against diffrax on Thornton-Ning: test_strong_damping_gear_agrees_with_diffrax
    "test_gear_and_diffrax_agree_at_the_threshold[displacement]",
    # the fit of (mu, s); the fit of mu, Python and command line: the rest of test_oblique_fit
    "test_recovers_friction_and_stiffness_ratio",
    # the command line's fit with the DMT law and DMT's d e_t/d mu (a fit program of its own);
    # the same command with Hertz-Tsuji: test_command_line_round_trip; the oblique derivatives
    # against central differences: test_oblique.py; DMT and JKR in float32: test_oblique.py
    "test_command_line_fits_an_adhesive_law",
    # the reference's own derivative (its jvp, ~20 s of compilation) against Gear's; Gear's
    # against the exact one and a central difference of the reference: test_reference
    "test_reference_derivative_is_gears",
    # the fit of mu through Gear's oblique solve (its own compiled fit, ~45 s cold): its curve
    # and Jacobian against the diffrax fit's; Gear's oblique outcomes against the chain's, on
    # three normal laws: test_oblique_gear; `--solver` of `jaxdem fit` refused where it does
    # not apply: test_oblique_fit
    "test_gear_fit_is_the_diffrax_fit",
    # jax.grad through Gear's oblique solve (its transposed columns, ~40 s cold) against its
    # jvp and the chain's grad; Gear's oblique outcomes against the chain's: test_oblique_gear;
    # the chain's reverse mode against its forward mode and central differences: test_oblique
    "test_gear_reverse_mode_is_the_chains",
    # jax.grad of the critical sticking velocity (its implicit-function rule, ~45 s a model
    # cold), against central differences; vmap and jit of it: test_transforms; the concrete
    # sensitivity's gradient (the same formula): test_calibrate (slow tier). Its own.
    "test_grad_of_the_critical_sticking_velocity_is_its_central_difference",
    # jax.hessian of an oblique batch, both solvers (~175 s cold); first-order reverse mode
    # against forward mode: test_oblique.py::test_derivatives_against_central_differences
    "test_hessian_of_a_batch_on_both_solvers",
    # float32 on Gear's oblique path (its float32 program, ~19 s cold); the same guards and
    # arming in float32 on the diffrax chain: test_float32_decides_what_float64_decides[diffrax]
    "test_float32_decides_what_float64_decides[gear]",
    # d e_t/d mu through JKR (its own fit program, ~19 s cold); DMT's likewise just above; the
    # oblique derivatives against central differences (Hertz-Tsuji): test_oblique.py
    "test_jkr_derivative_is_its_central_difference",
    # The suite's time (a clean clone at 665 s): programs of their own, each property also
    # checked by the default run where named. d v_cs/d(parameters) against central
    # differences (~43 s); JKR's v_cs and its gradient: test_adhesive_laws
    "test_gradient_of_the_critical_sticking_velocity_matches_central_differences",
    # calibrate's exact inverse without adhesion (~36 s); calibrate's exact inverse on a
    # registered law: test_contact_model.py::test_sweep_vcs_and_calibration_paths
    "test_calibrated_damping_is_the_exact_inverse_without_adhesion",
    # the three-parameter curve fit (~35 s); the fit of known parameters from the command
    # line: test_io.py::test_fit_recovers_known_parameters
    "test_curve_fit_recovers_alpha_adhesion_and_yield_strength",
    # XLA's default emitters give the suite's numbers (~31 s: a process of its own); no other
    # test checks it; importing jaxdem changes nothing: the rest of test_cache
    "test_a_process_that_configures_nothing_gives_the_suites_numbers",
    # Gear's oblique batch in its lane bucket (~16 s); the diffrax chain's: [diffrax]
    "test_a_batch_runs_in_its_lane_bucket[gear-_oblique_gear._solve_gear_jit]",
    # sensitivities() in grazing cases (~35 s: its 13-tangent program of its own): finite just
    # above yield and v_cs, NaN and not smooth where stuck; jax.grad of the elastic-plastic
    # impact in every parameter, finite and against central differences: test_impact; NaN
    # derivatives of invalid inputs: test_trust
    "test_gradients_are_finite_in_grazing_cases_and_flagged_where_the_outcome_jumps",
    # four XLA host devices in a child; host-thread splits: test_sweep, test_impact
    "test_sharded_over_four_devices_matches_one",
    # twice the steps on random elastic-plastic batches; the high step count on the reference
    # grid: test_reference.py (both models), and [elastic] here
    "test_outcome_unchanged_with_twice_the_steps[elastic-plastic]",
    # notebooks whose computations the tests make: test_reference (Gear against diffrax) and
    # test_calibrate (calibration and the curve fit)
    "test_notebook_runs[gear_vs_diffrax.ipynb]",
    "test_notebook_runs[calibration.ipynb]",
    # the inference of the limestone constants: its v_cs bisection and its derivatives of e^2
    # in the inputs are the default run's (test_transforms: vmap of the v_cs, forward and reverse
    # derivatives; test_sweep); its one optax step (smoke mode) is its own
    "test_notebook_runs[infer_constants.ipynb]",
    # their own: the five laws' declarations of the parameters they read (a 16-lane program of
    # each law), and the angle,e_t fit's refusal of data an adhesive law captures
    *(
        f"test_a_law_reads_exactly_the_parameters_it_declares[{law}]"
        for law in ("elastic", "elastic-plastic", "jkr", "dmt", "thornton-ning")
    ),
    "test_command_line_refuses_data_the_law_captures",
    # JKR's force criterion at normal incidence: its displacement criterion is the default run's
    "test_normal_incidence_is_the_head_on_impact[jkr-force]",
    # The suite's time again (a clean clone at 658 s, with the turning point of stuck impacts):
    # the curve fit's standard errors covering the truth under 1 % noise (~32 s), its own;
    # calibrate with adhesion reproducing its target (~27 s): calibrate's inverse, exact, on a
    # registered law: test_contact_model.py::test_sweep_vcs_and_calibration_paths; the v_cs run
    # resumed after a kill (~14 s): the same chunk store (`io.run_chunks`) resumed: [sweep]
    "test_curve_fit_uncertainty_covers_the_truth_with_1_percent_noise",
    "test_calibrated_damping_with_adhesion_reproduces_the_target",
    "test_killed_run_resumes_from_its_chunks[vcs]",
}


def pytest_collection_modifyitems(config, items):
    import pytest

    for item in items:
        if item.name in SLOW:
            item.add_marker(pytest.mark.slow)
        module = item.module.__name__.rsplit(".", 1)[-1]
        group = module if module in GROUPED_MODULES else SHARED_PROGRAMS.get(item.name)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
