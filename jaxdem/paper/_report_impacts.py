r"""The report's section on Figs. 2–4 of `jaxdem reproduce`: the single impacts at
$R^{eff} = 0.3$ µm (phases, sticking with oscillations, force–displacement loops), both models
where they differ (0.1 µm, not in the paper), and the prose and table beside them; every number
computed in the run. The other sections are in `_report`.
"""

from __future__ import annotations

import pathlib
from typing import Any, NamedTuple

import numpy as np

from .._params import (
    yield_overlap,
)
from ..io import limestone
from ..plot import pyplot
from ..studies import DETACHED, STATUS_NAMES, STUCK
from ._experiments import (
    PAPER_ALPHAS,
    PHASE_LABELS,
    R_PAPER,
    R_SMALL,
    RING_STEPS_PER_CONTACT,
    V_FAST,
    V_SLOW,
    V_SMALL,
    Batch,
    Settings,
    _fmt,
    _np,
    _phases,
    _subset,
    _trajectory,
    _until_second_turn,
    _velocity,
    ringing,
)
from ._report import _save


class _Impacts(NamedTuple):
    """What the figures of the single impacts share: the batch, the main model's outcome
    (arrays per case) and the ringing paths continued past sticking."""

    batch: Batch
    main_model: str
    outcome: Any
    status: np.ndarray
    e: np.ndarray
    h_max: np.ndarray
    h_a: np.ndarray
    yielded: np.ndarray
    ring: dict[int, dict[str, np.ndarray]]

    def index(self, r_: float, v_: float, a_: float) -> int:
        return self.batch.index("small" if r_ == R_SMALL else "paper", r_, v_, a_)


def _single_impacts(settings: Settings, batch: Batch) -> _Impacts:
    main_model = settings.models[-1]
    ep = batch.outcomes[main_model]
    ctx = _Impacts(
        batch,
        main_model,
        ep,
        np.asarray(ep.status),
        _np(ep.restitution),
        _np(ep.max_overlap),
        _np(ep.detachment_overlap),
        np.asarray(ep.yielded),
        {},
    )
    # The paths continued past sticking (Figs. 2 bottom, 3 and 4), elastic-plastic.
    ring_cases = [ctx.index(R_PAPER, v, aa) for v in (V_SLOW, V_FAST) for aa in PAPER_ALPHAS]
    rings = ringing(
        _subset(batch.params, batch.v0, ring_cases),
        batch.v0[ring_cases],
        model=main_model,
        max_steps=settings.ring_steps,
        steps_per_contact=RING_STEPS_PER_CONTACT,
    )
    ctx.ring.update(zip(ring_cases, rings, strict=True))
    return ctx


def _fig2_phases(ctx: _Impacts, out: pathlib.Path) -> str:
    """Fig. 2: the phases of one detaching and one sticking impact (alpha_d = 0.2). The sticking
    one is decided early (docs/model.md §3), so its row shows the path continued past the
    decision (`ringing`), up to its second turning point."""
    plt = pyplot()
    ep, status, e, h_a, cases = ctx.outcome, ctx.status, ctx.e, ctx.h_a, ctx.batch.cases
    i_fast, i_slow = ctx.index(R_PAPER, V_FAST, 0.2), ctx.index(R_PAPER, V_SLOW, 0.2)
    ring = ctx.ring
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    for row, i in enumerate((i_fast, i_slow)):
        tr = _trajectory(ep, i)
        decided = float(tr["t"][-1])
        if row == 1:
            tr = _until_second_turn(ring[i])
        ph = _phases(tr, h_a[i])
        for k, label in enumerate(PHASE_LABELS):
            sel = ph == k
            if np.any(sel):
                axes[row, 0].plot(
                    tr["h"][sel] * 1e9,
                    tr["force"][sel] * 1e9,
                    ".",
                    ms=1.5,
                    color=f"C{k}",
                    label=label,
                )
                axes[row, 1].plot(
                    tr["t"][sel] * 1e9, tr["h"][sel] * 1e9, ".", ms=1.5, color=f"C{k}", label=label
                )
        name = STATUS_NAMES[int(status[i])]
        axes[row, 0].set_title(f"{_velocity(cases[i][2])}, α_d = 0.2: {name}, e = {e[i]:.3f}")
        axes[row, 0].set_xlabel("overlap h (nm)")
        axes[row, 0].set_ylabel("normal force F (nN)")
        axes[row, 1].set_xlabel("time t (ns)")
        axes[row, 1].set_ylabel("overlap h (nm)")
        if row == 0:
            axes[row, 1].set_title("until jaxdem.impact decides (docs/model.md §3)")
        else:
            axes[row, 1].axvline(decided * 1e9, ls="--", color="k", lw=0.8, label="decided: stuck")
            axes[row, 1].set_title("continued past the decision (dashed)")
        for ax in axes[row]:
            ax.axhline(0, color="0.6", lw=0.6)
            ax.legend(fontsize=7, markerscale=6)
    fig.suptitle(
        "Fig. 2: loading, unloading, detachment (top) and sticking (bottom), R_eff = 0.3 µm"
    )
    return _save(fig, out, "fig2_phases.png")


def _fig3_ringing(ctx: _Impacts, out: pathlib.Path, h_eq: float) -> tuple[str, dict]:
    """Fig. 3: sticking with oscillations (2 mm/min, alpha_d = 0.2), rung down to h_eq; and
    the amplitudes and duration the text quotes."""
    plt = pyplot()
    tr3 = ctx.ring[ctx.index(R_PAPER, V_SLOW, 0.2)]
    # Amplitude about h_eq: at the first turning point, and over the last tenth of the path.
    tail = tr3["h"][-max(len(tr3["h"]) // 10, 1) :]
    amp_first = float(np.max(tr3["h"]) - h_eq)
    amp_last = float(np.max(np.abs(tail - h_eq)))
    ring_time = float(tr3["t"][-1])
    fig, (ax_h, ax_f) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ax_h.plot(tr3["t"] * 1e9, tr3["h"] * 1e9, lw=0.8)
    ax_h.axhline(h_eq * 1e9, ls="--", color="k", lw=0.8, label="h_eq: K h^1.5 = |F_h0|")
    ax_h.axhline(0, color="0.6", lw=0.6)
    ax_h.set_xlabel("time t (ns)")
    ax_h.set_ylabel("overlap h (nm)")
    ax_h.legend(fontsize=8)
    ax_f.plot(tr3["h"] * 1e9, tr3["force"] * 1e9, lw=0.6)
    ax_f.axhline(0, color="0.6", lw=0.6)
    ax_f.set_xlabel("overlap h (nm)")
    ax_f.set_ylabel("normal force F (nN)")
    fig.suptitle("Fig. 3: sticking with oscillations, α_d = 0.2, v0 = 2 mm/min, R_eff = 0.3 µm")
    name = _save(fig, out, "fig3_sticking_oscillations.png")
    return name, dict(amp_first=amp_first, amp_last=amp_last, ring_time=ring_time)


def _fig4_loops(ctx: _Impacts, out: pathlib.Path) -> str:
    """Fig. 4: force-displacement loops at 2 mm/min and 2 m/min for the paper's four alpha_d."""
    plt = pyplot()
    status, ring, main_model = ctx.status, ctx.ring, ctx.main_model
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for ax, v in zip(axes, (V_SLOW, V_FAST), strict=True):
        for j, aa in enumerate(PAPER_ALPHAS):
            i = ctx.index(R_PAPER, v, aa)
            tr = ring[i]
            ax.plot(
                tr["h"] * 1e9,
                tr["force"] * 1e9,
                lw=0.8,
                color=f"C{j}",
                label=f"α_d = {aa:g}: {STATUS_NAMES[int(status[i])]}",
            )
        from ..plot import loop_axes

        loop_axes(ax, f"v0 = {_velocity(v)}", legend=8)
    fig.suptitle(f"Fig. 4: force–displacement, R_eff = 0.3 µm, {main_model} model")
    return _save(fig, out, "fig4_force_displacement.png")


def _fig_models(ctx: _Impacts, out: pathlib.Path, paper_cases: list[int]) -> tuple:
    """Both models where they differ (0.1 µm, not a case of the paper): the figure, its table
    rows and how the two models compare on the paper's cases. None if only one model ran."""
    outcomes = ctx.batch.outcomes
    if len(outcomes) != 2:
        return None, [], {}
    plt = pyplot()
    cases, status, e, h_max, h_a = ctx.batch.cases, ctx.status, ctx.e, ctx.h_max, ctx.h_a
    nums: dict[str, Any] = {}
    model_rows: list[str] = []
    el = outcomes["elastic"]
    diff = np.abs(_np(el.max_overlap) - h_max)[paper_cases] / h_max[paper_cases]
    same = np.asarray(el.status)[paper_cases] == status[paper_cases]
    nums["models_max_rel_diff_paper"] = float(np.max(diff))
    nums["models_same_status_paper"] = bool(np.all(same))
    small = [ctx.index(R_SMALL, V_SMALL, aa) for aa in PAPER_ALPHAS]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for j, i in enumerate(small):
        for ax, o in zip(axes, outcomes.values(), strict=True):
            tr = _trajectory(o, i)
            ax.plot(
                tr["h"] * 1e9,
                tr["force"] * 1e9,
                lw=0.9,
                color=f"C{j}",
                label=f"α_d = {cases[i][3]:g}: {STATUS_NAMES[int(o.status[i])]}",
            )
        model_rows.append(
            f"| {cases[i][3]:g} | {STATUS_NAMES[int(el.status[i])]} "
            f"({_fmt(float(el.restitution[i]), 3)}) | {STATUS_NAMES[int(status[i])]} "
            f"({_fmt(e[i], 3)}) | {h_max[i] * 1e9:.4g} | {h_a[i] * 1e9:.4g} |"
        )
    for ax, m in zip(axes, outcomes, strict=True):
        ax.axhline(0, color="0.6", lw=0.6)
        ax.axvline(
            float(yield_overlap(limestone(r_eff=R_SMALL))) * 1e9,
            ls=":",
            color="k",
            lw=0.8,
            label="h_Y",
        )
        ax.set_xlabel("overlap h (nm)")
        ax.set_ylabel("normal force F (nN)")
        ax.set_title(m)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"Both models where they differ: R_eff = 0.1 µm, v0 = {V_SMALL:g} m/s "
        "(not a case of the paper)"
    )
    fig_models = _save(fig, out, "fig4_models_small_particle.png")

    return fig_models, model_rows, nums


def _impacts_section(
    settings: Settings, out: pathlib.Path, derived: dict, batch: Batch
) -> tuple[str, dict]:
    """Figs. 2–4: single impacts at 0.3 µm (both velocities, α_d = 0 and the paper's four)."""
    ctx = _single_impacts(settings, batch)
    cases, status, e = batch.cases, ctx.status, ctx.e
    h_max, yielded = ctx.h_max, ctx.yielded
    h_eq = derived["h_eq"]
    fig2 = _fig2_phases(ctx, out)
    fig3, ringing_nums = _fig3_ringing(ctx, out, h_eq)
    amp_first, amp_last = ringing_nums["amp_first"], ringing_nums["amp_last"]
    ring_time = ringing_nums["ring_time"]
    fig4 = _fig4_loops(ctx, out)

    # ---- Numbers for the text.
    at = {(cases[i][2], cases[i][3]): i for i in batch.group("paper")}
    fast_detached = [aa for aa in PAPER_ALPHAS if status[at[(V_FAST, aa)]] == DETACHED]
    slow_stuck = [aa for aa in PAPER_ALPHAS if status[at[(V_SLOW, aa)]] == STUCK]
    paper_cases = list(at.values())
    any_yield = bool(np.any(yielded[paper_cases]))
    nums: dict[str, Any] = dict(
        fast_detached=fast_detached,
        slow_stuck=slow_stuck,
        any_yield_paper=any_yield,
        h_max_paper=float(np.max(h_max[paper_cases])),
        amp_first=amp_first,
        amp_last=amp_last,
        e_alpha0=[float(e[at[(v, 0.0)]]) for v in (V_SLOW, V_FAST)],
    )
    fig_models, model_rows, model_nums = _fig_models(ctx, out, paper_cases)
    nums.update(model_nums)

    figures = dict(fig2=fig2, fig3=fig3, fig4=fig4, models=fig_models)
    text = _impacts_text(ctx, derived, figures, nums, at, model_rows, ring_time)
    return text, nums


def _impacts_text(
    ctx: _Impacts,
    derived: dict,
    figures: dict,
    nums: dict,
    at: dict,
    model_rows: list[str],
    ring_time: float,
) -> str:
    """The report's prose and table for Figs. 2–4, every number from the run."""
    alphas = (0.0, *PAPER_ALPHAS)
    ep, status, e, h_max, yielded = ctx.outcome, ctx.status, ctx.e, ctx.h_max, ctx.yielded
    fig2, fig3, fig4, fig_models = (figures[k] for k in ("fig2", "fig3", "fig4", "models"))
    fast_detached, slow_stuck = nums["fast_detached"], nums["slow_stuck"]
    amp_first, amp_last, h_eq = nums["amp_first"], nums["amp_last"], derived["h_eq"]
    any_yield = nums["any_yield_paper"]
    rows = []
    for v in (V_SLOW, V_FAST):
        for aa in alphas:
            i = at[(v, aa)]
            rows.append(
                f"| {_velocity(v)} | {aa:g} | {STATUS_NAMES[int(status[i])]} | {_fmt(e[i], 4)} | "
                f"{h_max[i] * 1e9:.4g} | {bool(yielded[i])} | {_np(ep.contact_time)[i]:.3g} | "
                f"{_np(ep.energy_damping)[i]:.3g} |"
            )
    fast_all = len(fast_detached) == len(PAPER_ALPHAS)
    lines = [
        "## Figs. 2–4: single impacts at R_eff = 0.3 µm",
        "",
        '**Paper:** "The higher impact velocity is of restitutive character and results in '
        "detachment of particles occurring after the single loading-unloading loop (Fig. 4a). "
        "On the contrary, low velocity is of adhesive character and leads to sticking and "
        'highly hysteretic oscillations (Fig. 4b)." Fig. 2: a) loading, b) unloading, '
        "c) detachment, d) sticking; Fig. 3: sticking with oscillations at α_d = 0.2.",
        "",
        f"![Fig. 2]({fig2})",
        "",
        f"![Fig. 3]({fig3})",
        "",
        f"![Fig. 4]({fig4})",
        "",
        "| v0 | α_d | outcome | e | h_max (nm) | yielded | contact time (s) | damping loss (J) |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "**Agrees:** at 2 mm/min every damped impact sticks "
        f"(α_d = {', '.join(f'{x:g}' for x in slow_stuck) or 'none'}) and rings down to the "
        f"adhesive equilibrium h_eq = {h_eq * 1e9:.4g} nm (Fig. 3: the amplitude about h_eq "
        f"falls from {amp_first * 1e9:.3g} nm at the first turning point to "
        f"{amp_last * 1e9:.2g} nm in the last tenth of the {ring_time * 1e9:.3g} ns shown); "
        "at 2 m/min the impact at α_d = 0.2 "
        f"{'detaches after one loop' if 0.2 in fast_detached else 'does not detach'} "
        "(Fig. 2 top).",
        "",
        (
            "**Differs:** at 2 m/min jaxdem detaches at every α_d, as the paper says."
            if fast_all
            else "**Differs:** at 2 m/min jaxdem detaches only for α_d = "
            f"{', '.join(f'{x:g}' for x in fast_detached) or 'none'}; the more damped impacts "
            "stick. 2 m/min is close to jaxdem's v_cs at 0.3 µm (Fig. 5), which rests on the "
            "assumed E, ρ and |a_F0| (docs/model.md §7), none of which the paper gives; the paper's "
            "statement needs v_cs(0.3 µm) below 2 m/min for every α_d, i.e. other values of "
            "these parameters."
        ),
        "",
        f"**Yield:** with the assumed E = 70 GPa, h_Y = {derived['h_y'] * 1e9:.4g} nm at 0.3 µm "
        f"and the largest overlap of these impacts is {nums['h_max_paper'] * 1e9:.4g} nm: "
        f"{'some impacts yield' if any_yield else 'none of them yields'}, so h_A = 0 and the "
        "elastic and elastic-plastic models coincide here"
        + (
            f" (largest relative difference in h_max {nums['models_max_rel_diff_paper']:.1e}, "
            f"same outcome in every case: {nums['models_same_status_paper']})."
            if "models_max_rel_diff_paper" in nums
            else "."
        )
        + ' The paper\'s "highly hysteretic" loops at the low velocity are therefore, in '
        "jaxdem, the damping loops of repeated elastic contacts, not plastic hysteresis.",
        "",
        "**Caption vs text:** the Fig. 4 caption labels a) 2 mm/min and b) 2 m/min, the text "
        "calls the detaching (fast) case 4a and the sticking (slow) one 4b. The panels above "
        "are labelled by velocity.",
        "",
        "**Without damping** (α_d = 0) and without yield the impact is conservative: it "
        f"detaches with e = {nums['e_alpha0'][0]:.6f} at 2 mm/min and {nums['e_alpha0'][1]:.6f} "
        "at 2 m/min (exactly 1 in theory; at 2 mm/min the well speed is ~"
        f"{derived['v_well'] / V_SLOW:.0f} × v0, so a relative energy error ε becomes "
        '~(v_c/v0)² ε in e). The paper shows α_d = 0 only to illustrate "non-viscous '
        'elastic-plastic adhesive behaviour"; in jaxdem, with no yield at these speeds, '
        "nothing dissipates energy then, so nothing can stick.",
        "",
        "Decisions of docs/model.md §2 that shape these loops: the continuous yield law (eq. 13 as "
        "printed would drop the force by 50 % at h_Y), and damping on the elastic overlap "
        "(h − h_A)^(1/4) (identical to eq. 7 while h_A = 0, i.e. in every case above).",
        "",
    ]
    if fig_models is not None:
        lines += [
            "### Both models where it matters (not in the paper)",
            "",
            f"At R_eff = 0.1 µm, v0 = {V_SMALL:g} m/s the particles yield "
            f"(h_Y = {float(yield_overlap(limestone(r_eff=R_SMALL))) * 1e9:.3g} nm): plastic "
            "work and the history-dependent adhesion (h_A > 0, eq. 9) make the elastic-plastic "
            "impact stick where the elastic one detaches — the mechanism behind the widening "
            "gap of Fig. 5.",
            "",
            f"![both models]({fig_models})",
            "",
            "| α_d | elastic (e) | elastic-plastic (e) | h_max (nm) | h_A (nm) |",
            "|---|---|---|---|---|",
            *model_rows,
            "",
        ]
    return "\n".join(lines)
