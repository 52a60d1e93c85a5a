r"""The report of `jaxdem reproduce`: one function per figure, and the prose beside each (an
edge module). Every number in `REPORT.md` is computed in the run; matplotlib is imported lazily.

This module holds what the figures share, the parameters, Fig. 5, the restitution table and the
Gear-against-diffrax sections; the single impacts (Figs. 2–4) are in `_report_impacts`.
"""

from __future__ import annotations

import math
import pathlib

import jax
import numpy as np

from .._params import (
    contact_velocity,
    damping_from_restitution,
    effective_mass,
    effective_modulus,
    hertz_contact_time,
    hertz_stiffness,
    restitution_from_damping,
    yield_overlap,
)
from ..io import limestone
from ..plot import plot_fig5, save_figure
from ..studies import DEFAULT_STEPS_PER_CONTACT, DETACHED, STATUS_NAMES, VcsStatus, impact
from ._experiments import (
    PAPER_ALPHAS,
    PAPER_XI,
    R_PAPER,
    V_FAST,
    XI_V0,
    Batch,
    Settings,
    _fmt,
    _np,
    _subset,
    _velocity,
    adhesive_equilibrium,
    fig5_data,
)

XI_HEADING = "## The restitution table: α_d ↔ ξ"


def _save(fig, out: pathlib.Path, name: str) -> str:
    save_figure(fig, str(out / name))
    return name


def _parameters_section(settings: Settings) -> tuple[str, dict]:
    p = limestone()
    e_eff, k = float(effective_modulus(p)), float(hertz_stiffness(p))
    m = float(effective_mass(p))
    h_y = float(yield_overlap(p))
    v_well = math.sqrt(abs(float(p.adhesion_force)) * float(p.separation) / m)
    t_c = float(hertz_contact_time(p, V_FAST))
    h_eq = float(adhesive_equilibrium(p))
    paper = {"r_eff", "adhesion_force", "yield_strength", "kappa_p", "kappa_a", "alpha_d"}
    rows = [
        ("youngs_modulus", "E", "Pa"),
        ("poisson_ratio", "ν", "–"),
        ("density", "ρ", "kg/m³"),
        ("separation", "|a_F0|", "m"),
        ("r_eff", "R_eff", "m"),
        ("mass_factor", "m_eff / (4/3 π ρ R_eff³)", "–"),
        ("adhesion_force", "F_h0", "N"),
        ("yield_strength", "p_f", "Pa"),
        ("kappa_p", "κ_p", "–"),
        ("kappa_a", "κ_A", "–"),
        ("alpha_d", "α_d", "–"),
    ]
    lines = [
        "## Parameters",
        "",
        "The limestone preset (`jaxdem.limestone()`, docs/model.md §7). The paper gives F_h0, p_f, "
        "κ_p, κ_A and R_eff; **E, ν, ρ and |a_F0| are not in the paper** and are assumed "
        "(calcite). Every result below depends on them, through the stiffness K, the mass and "
        "the well depth.",
        "",
        "| parameter | symbol | value | unit | source |",
        "|---|---|---|---|---|",
    ]
    for name, sym, unit in rows:
        src = (
            "paper"
            if name in paper
            else ("two identical spheres" if name == "mass_factor" else "**assumed**")
        )
        lines.append(f"| `{name}` | {sym} | {float(getattr(p, name)):.4g} | {unit} | {src} |")
    lines += [
        "",
        "Derived at R_eff = 0.3 µm: "
        f"E_eff = {e_eff:.4g} Pa, K = {k:.4g} N/m^1.5, m_eff = {m:.4g} kg, "
        f"yield overlap h_Y = {h_y * 1e9:.4g} nm (eq. 11), adhesive equilibrium "
        f"h_eq = (|F_h0|/K)^(2/3) = {h_eq * 1e9:.4g} nm, jump-in well speed "
        f"√(|F_h0||a_F0|/m_eff) = {v_well:.4g} m/s, Hertz contact time at 2 m/min "
        f"t_c = {t_c:.4g} s.",
        "",
    ]
    return "\n".join(lines), dict(h_y=h_y, h_eq=h_eq, v_well=v_well, k=k, m=m)


def _fig5_section(settings: Settings, out: pathlib.Path) -> tuple[str, dict]:
    d = fig5_data(settings.fig5_radii, settings.fig5_alphas, settings.fig5_rtol)
    fig = plot_fig5(d, mark=(V_FAST, "2 m/min"))
    name = _save(fig, out, "fig5_critical_sticking_velocity.png")

    ve, vp = d["v_cs_elastic"], d["v_cs_elastic_plastic"]
    ok = (d["status_elastic"] == VcsStatus.OK) & (d["status_elastic_plastic"] == VcsStatus.OK)
    logr = np.log(d["r_eff"])
    exponents = [float(np.polyfit(logr, np.log(ve[i]), 1)[0]) for i in range(len(d["alpha_d"]))]
    ratio = vp / ve
    falls = bool(np.all(np.diff(ve, axis=1) < 0) and np.all(np.diff(vp, axis=1) < 0))
    plastic_above = bool(np.all(vp >= ve * (1 - settings.fig5_rtol * 2)))
    widening = bool(np.all(ratio[:, 0] > ratio[:, -1]))
    more_damping = bool(np.all(np.diff(ve, axis=0) > 0) and np.all(np.diff(vp, axis=0) > 0))
    above_est = ve / d["estimate"] - 1
    # v_cs at 0.3 µm, interpolated in log-log (the elastic lines are straight there).
    at_ref = np.exp([np.interp(np.log(R_PAPER), logr, np.log(ve[i])) for i in range(len(ve))])
    rows = [
        f"| {a:g} | {exponents[i]:+.3f} | {ve[i, 0]:.4g} | {vp[i, 0]:.4g} | {ratio[i, 0]:.3g} | "
        f"{ratio[i, -1]:.3g} | {100 * above_est[i].min():.0f}–{100 * above_est[i].max():.0f} % |"
        for i, a in enumerate(d["alpha_d"])
    ]
    nums = dict(
        all_ok=bool(np.all(ok)),
        exponents=exponents,
        falls=falls,
        plastic_above=plastic_above,
        widening=widening,
        more_damping=more_damping,
        n=int(ve.size * 2),
    )

    def yes(flag: bool) -> str:
        return "yes" if flag else "**no**"

    lines = [
        "## Fig. 5: critical sticking velocity against R_eff",
        "",
        "**Paper:** \"the straight lines 1', 2', 3' and 4' exhibit the results obtained in "
        "using the elastic model, while curves 1, 2, 3 and 4 illustrate the increased role of "
        'elastic-plastic deformation for smaller particles"; "Critical sticking velocity '
        'v_cs decreases if the effective radius of the particle is higher"; "The '
        "propagation of plastic deformation ... increases critical sticking velocity, "
        "considerably deviating from the elastic solution when the particle size is "
        'decreased. The increase of viscous damping considerably increases this tendency."',
        "",
        f"![Fig. 5]({name})",
        "",
        f"{nums['n']} critical velocities ({len(d['r_eff'])} radii from 0.1 to 1 µm, bisection "
        f"to a relative tolerance of {settings.fig5_rtol:g}); every one found: "
        f"{yes(nums['all_ok'])}.",
        "",
        "| α_d | elastic slope d ln v_cs / d ln R | elastic v_cs at 0.1 µm (m/s) | "
        "elastic-plastic v_cs at 0.1 µm (m/s) | ratio at 0.1 µm | ratio at 1 µm | "
        "elastic above estimate |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"- v_cs falls as R_eff grows (both models, every α_d): {yes(falls)}.",
        "- Elastic: straight lines in log–log, slope "
        f"{min(exponents):+.3f} to {max(exponents):+.3f}; with F_h0 fixed the energy balance "
        "gives exactly −3/2 (the well is fixed, m_eff ∝ R³).",
        f"- Elastic-plastic ≥ elastic: {yes(plastic_above)}; the gap widens as the particles "
        f"get smaller: {yes(widening)}; more damping, higher v_cs: {yes(more_damping)}.",
        f"- At 0.3 µm (log–log interpolation) the elastic v_cs is "
        f"{at_ref[0]:.3g}–{at_ref[-1]:.3g} m/s for α_d = {d['alpha_d'][0]:g}–"
        f"{d['alpha_d'][-1]:g}, against 2 m/min = {V_FAST:.3g} m/s: this is why the fast "
        "impact of Fig. 4 detaches only at low damping here.",
        "",
        "**Differs:** the paper's Fig. 5 has no numbers we can check against beyond these "
        "trends, and jaxdem's absolute v_cs rest on the assumed E, ρ and |a_F0|. The elastic "
        f"v_cs lies {100 * above_est.min():.0f}–{100 * above_est.max():.0f} % above the energy "
        "estimate √((2W/m)(1−e²)/e²) (dotted), which ignores F_h0 acting during contact "
        "(docs/model.md §5). The elastic-plastic curves depend on the decision to damp the elastic "
        "overlap (h − h_A)^(1/4): docs/model.md §2 records that the printed h^(1/4) moves v_cs at "
        "0.1 µm, α_d = 0.2 by a factor of about 5.",
        "",
    ]
    return "\n".join(lines), nums


def _xi_section(settings: Settings, out: pathlib.Path, batch: Batch) -> tuple[str, dict]:
    from ..studies import calibrate_damping

    a = np.asarray(PAPER_ALPHAS)
    xi = np.asarray(PAPER_XI)
    e_all = _np(batch.outcomes["elastic"].restitution)
    sim = np.array([[e_all[batch.index("xi", R_PAPER, v, aa)] for v in XI_V0] for aa in a])
    exact = _np(restitution_from_damping(a))
    alpha_exact = _np(damping_from_restitution(xi))
    if settings.calibrate:
        fit = calibrate_damping(xi, limestone(adhesion_force=0.0), 1.0, model="elastic")
        alpha_fit = _np(fit.alpha_d)
        converged = np.asarray(fit.converged)
    else:
        alpha_fit = np.full_like(a, np.nan)
        converged = np.zeros(a.shape, bool)
    rows = []
    for i in range(len(a)):
        fit_text = (
            f"{alpha_fit[i]:.6f}{'' if converged[i] else ' (not converged)'}"
            if settings.calibrate
            else "– (skipped: --smoke)"
        )
        rows.append(
            f"| {a[i]:.1f} | {xi[i]:.2f} | {sim[i, 1]:.6f} | {exact[i]:.6f} | "
            f"{np.max(np.abs(sim[i] - exact[i])):.1e} | {fit_text} | {alpha_exact[i]:.6f} |"
        )
    i_worst = int(np.argmax(np.abs(exact - xi)))
    n_rounded = int(np.sum(np.round(exact, 2) == xi))
    nums = dict(
        max_sim_error=float(np.max(np.abs(sim - exact[:, None]))),
        max_paper_error=float(np.max(np.abs(exact - xi))),
        max_fit_error=float(np.nanmax(np.abs(alpha_fit - alpha_exact)))
        if settings.calibrate
        else float("nan"),
    )
    lines = [
        XI_HEADING,
        "",
        '**Paper:** "The above values of damping factors respond to coefficients of '
        'restitution: ξ1 = 1.0; ξ2 ≈ 0.76; ξ3 ≈ 0.65; ξ4 ≈ 0.56; ξ5 ≈ 0.48" for α_d = 0, 0.2, '
        "0.3, 0.4, 0.5.",
        "",
        "jaxdem's e is simulated without adhesion (F_h0 = 0, elastic) at v0 = 1e-3 and 1 m/s "
        "(the column shows 1 m/s; the next, the larger deviation of the two from the exact "
        "value); the exact value is Antypov & Elliott (2011), ln e = −π α_d/√(5 − α_d²); the "
        "last two columns invert the paper's ξ: by `jaxdem.calibrate_damping` (Newton's method "
        "on the derivative through the Gear integration, v0 = 1 m/s) and by the exact formula.",
        "",
        "| α_d | ξ (paper) | e (jaxdem, F_h0 = 0) | e (Antypov–Elliott) | max \\|e − exact\\| | "
        "α_d from paper ξ (calibrate_damping) | α_d from paper ξ (exact) |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"**Agrees:** the simulated e matches the exact value to {nums['max_sim_error']:.1e} "
        "at both velocities (it is velocity independent, as it must be for Hertz + Tsuji); the "
        f"paper's two-digit ξ agree with the exact values to {nums['max_paper_error']:.3f}; "
        f"{n_rounded} of {len(a)} are the exact value rounded to two digits, the largest gap "
        f"is at α_d = {a[i_worst]:g} (exact {exact[i_worst]:.4f}, printed {xi[i_worst]:.2f}): "
        'the paper\'s "≈" is looser than its rounding there.'
        + (
            f" `calibrate_damping` recovers the exact inverse to {nums['max_fit_error']:.1e}."
            if settings.calibrate
            else ""
        ),
        "",
        "**Why it agrees:** the damping factor is applied with the reduced mass, "
        "F_diss = α_d √(m_eff K) h^(1/4) ḣ (docs/model.md §1): the convention under which the "
        "paper's α_d give its ξ. The inverse of a rounded ξ differs from the paper's α_d by "
        f"up to {float(np.max(np.abs(alpha_exact - a))):.3f}: the table is only as precise as "
        "its two digits.",
        "",
    ]
    return "\n".join(lines), nums


def _agreement_section(settings: Settings, out: pathlib.Path, batch: Batch) -> tuple[str, dict]:
    idx_all = batch.group("agree")
    params = _subset(batch.params, batch.v0, idx_all)
    vb = batch.v0[idx_all]
    rows, worst = [], {}
    for model in settings.agree_models:
        g = jax.tree.map(
            lambda x: np.asarray(x)[idx_all], batch.outcomes[model]._replace(trajectory=None)
        )
        d = impact(params, vb, model=model, solver="diffrax")
        gs, ds = np.asarray(g.status), np.asarray(d.status)
        ge, de = _np(g.restitution), _np(d.restitution)
        vc = _np(contact_velocity(params, vb))
        kappa = vc**2 / (np.where(de > 0, de, 1.0) * vb) ** 2
        e_diff = np.where((gs == DETACHED) & (ds == DETACHED), np.abs(ge - de), 0.0)
        h_rel = np.abs(_np(g.max_overlap) / _np(d.max_overlap) - 1)
        ha_rel = np.abs(_np(g.detachment_overlap) - _np(d.detachment_overlap)) / _np(d.max_overlap)
        worst[model] = dict(
            same_status=int(np.sum(gs == ds)),
            n=int(gs.size),
            e_diff=float(np.max(e_diff)),
            e_diff_well=float(np.max(np.where(kappa < 1e3, e_diff, 0.0))),
            h_rel=float(np.max(h_rel)),
            ha_rel=float(np.max(ha_rel)),
        )
        for idx, case in enumerate(batch.cases[i] for i in idx_all):
            rows.append(
                f"| {model} | {case[3]:g} | {case[1] * 1e6:g} | "
                f"{_velocity(case[2])} | {STATUS_NAMES[int(gs[idx])]} | "
                f"{STATUS_NAMES[int(ds[idx])]} | {_fmt(ge[idx], 8)} | {_fmt(de[idx], 8)} | "
                f"{e_diff[idx]:.1e} | {kappa[idx]:.1e} | {h_rel[idx]:.1e} | {ha_rel[idx]:.1e} |"
            )
    summary = [
        f"- {m}: same outcome in {w['same_status']}/{w['n']} cases; largest |Δe| "
        f"{w['e_diff']:.1e} ({w['e_diff_well']:.1e} where κ_e < 10³); h_max {w['h_rel']:.1e}; "
        f"h_A/h_max {w['ha_rel']:.1e}."
        for m, w in worst.items()
    ]
    lines = [
        "## Gear against diffrax",
        "",
        "The paper integrates with Gear's 5th-order predictor–corrector; jaxdem does too "
        f"({DEFAULT_STEPS_PER_CONTACT} steps per Hertz contact time, steps landed on every "
        "phase change), and checks it against an independent adaptive solver (diffrax, phase "
        "by phase, joined at events). κ_e = v_c²/(e v0)² is the factor by which a relative "
        "energy error becomes a relative error in e: far below the jump-in well speed it is "
        "huge, and both solvers' e there are only as good as κ_e × their energy accuracy.",
        "",
        *summary,
        "",
        "| model | α_d | R_eff (µm) | v0 | Gear | diffrax | e (Gear) | e (diffrax) | \\|Δe\\| "
        "| κ_e | h_max rel. | h_A/h_max |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "The full grid and the convergence study are in `scripts/examples/gear_vs_diffrax.py`.",
        "",
    ]
    return "\n".join(lines), worst


# ----------------------------------------------------------------------------------------------
