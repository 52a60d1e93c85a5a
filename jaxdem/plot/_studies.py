"""Figures of the studies: v_cs against the radius (Fig. 5), the comparison of laws, a fit."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._style import loop_axes, pyplot


def plot_fig5(data: dict[str, np.ndarray], title: str = "", mark: tuple | None = None):
    """Paper Fig. 5 from `jaxdem.paper.fig5_data`: $v_{cs}$ (m/s) against $R^{eff}$ (µm),
    log–log, one colour per $\alpha_d$; elastic solid, elastic-plastic dashed, the energy
    estimate (docs/model.md §5) dotted. `mark=(v, label)` draws a horizontal line at `v` (m/s).
    Returns the matplotlib figure."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.8), constrained_layout=True)
    r_um = data["r_eff"] * 1e6
    for i, a in enumerate(data["alpha_d"]):
        colour = f"C{i}"
        ax.loglog(r_um, data["v_cs_elastic"][i], "-", color=colour, label=f"elastic, α_d = {a:g}")
        ax.loglog(
            r_um,
            data["v_cs_elastic_plastic"][i],
            "--",
            color=colour,
            label=f"elastic-plastic, α_d = {a:g}",
        )
        ax.loglog(r_um, data["estimate"][i], ":", color=colour, lw=0.8)
    if mark is not None:
        v, label = mark
        ax.axhline(v, color="0.4", lw=0.6)
        ax.text(r_um[-1], v, f" {label}", fontsize=7, va="bottom", ha="right")
    ax.set_xlabel("effective radius $R^{eff}$ (µm)")
    ax.set_ylabel("critical sticking velocity $v_{cs}$ (m/s)")
    ax.set_title(title or "Fig. 5 (dotted: energy estimate, docs/model.md §5)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return fig


def plot_comparison(cmp: Any, title: str = ""):
    """The laws side by side (`jaxdem.compare_laws`): restitution against $v_0$ (log axis; a
    marker at each law's $v_{cs}$, open where an impact left the small-strain range) and the
    force–displacement loops at `cmp.v_loop` (nm, nN). Returns the matplotlib figure."""
    plt = pyplot()
    fig, (ax_e, ax_f) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for i, (name, r) in enumerate(cmp.laws.items()):
        colour = f"C{i}"
        label = name if np.isnan(r.v_cs) else f"{name}, $v_{{cs}}$ = {r.v_cs:.3g} m/s"
        ax_e.semilogx(cmp.v0, r.restitution, "-", color=colour, label=label)
        bad = ~r.valid
        if np.any(bad):
            ax_e.semilogx(cmp.v0[bad], r.restitution[bad], "o", mfc="none", color=colour)
        if not np.isnan(r.v_cs):
            ax_e.axvline(r.v_cs, color=colour, lw=0.6, ls=":")
        traj = r.loop.trajectory.trimmed()
        ax_f.plot(traj.h * 1e9, traj.force * 1e9, color=colour, lw=1.1, label=name)
    ax_e.set_xlabel("impact velocity $v_0$ (m/s)")
    ax_e.set_ylabel("restitution e")
    ax_e.set_title(f"restitution (Tabor parameter μ = {cmp.tabor:.3g})")
    ax_e.grid(True, which="both", alpha=0.3)
    ax_e.legend(fontsize=7)
    loop_axes(ax_f, f"force–displacement at $v_0$ = {cmp.v_loop:.3g} m/s", legend=7)
    if title:
        fig.suptitle(title)
    return fig


def plot_fit(fit: Any, v0: Any, e: Any, sigma: Any = None, model: Any = "elastic-plastic",
             steps_per_contact: int = 200, samples: int = 32, seed: int = 0):  # fmt: skip
    """A fitted restitution curve (`jaxdem.fit_restitution_curve`): the data with error bars
    (`sigma`, or the fit's residual scatter), the fitted curve $e(v_0)$ and its 1-sigma band —
    the 16–84 % range of the curves of `samples` parameter sets drawn from the fit's Gaussian
    covariance. Returns the matplotlib figure."""
    import jax.numpy as jnp

    from ..studies import impact

    plt = pyplot()
    v0, e = np.asarray(v0, float), np.asarray(e, float)
    grid = np.geomspace(v0.min(), v0.max(), 48)
    rng = np.random.default_rng(seed)
    # Drawn in units of each field's standard error (the correlation matrix: the covariance of
    # values as different as alpha_d and p_f is too ill-scaled for numpy's PSD check).
    std = np.sqrt(np.diag(fit.covariance))
    z = rng.multivariate_normal(np.zeros(std.size), fit.correlation, size=samples)
    draws = fit.values + z * std
    # Draws outside a field's sign (e.g. alpha_d < 0) are reflected to keep every set valid.
    draws = np.where(np.sign(draws) == np.sign(fit.values), draws, -draws)
    draws = np.vstack([fit.values, draws])  # row 0: the fit itself (one batch, one compile)
    params = fit.params._replace(
        **{n: jnp.asarray(draws[:, i])[:, None] for i, n in enumerate(fit.names)}
    )
    curves = np.asarray(impact(params, jnp.asarray(grid)[None, :], model,
                               steps_per_contact=steps_per_contact).restitution)  # fmt: skip
    best, curves = curves[0], curves[1:]
    lo, hi = np.nanpercentile(curves, [16, 84], axis=0)
    if sigma is None:
        scatter = np.sqrt(np.sum((e - fit.restitution) ** 2) / max(e.size - len(fit.names), 1))
        yerr = np.full_like(e, scatter)
    else:
        yerr = np.broadcast_to(np.asarray(sigma, float), e.shape)
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    ax.fill_between(grid, lo, hi, color="C0", alpha=0.25, lw=0, label="1σ band")
    ax.semilogx(grid, best, "-", color="C0", label="fit")
    ax.errorbar(v0, e, yerr=yerr, fmt="ko", ms=4, capsize=2, label="data")
    text = ", ".join(
        f"{n} = {x:.4g} ± {s:.2g}" for n, x, s in zip(fit.names, fit.values, fit.std, strict=True)
    )
    ax.set_title(text, fontsize=8)
    ax.set_xlabel("impact velocity $v_0$ (m/s)")
    ax.set_ylabel("restitution e")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig
