"""Figures (the edge of the package: imports the core, never the reverse).

matplotlib is imported lazily, with the non-interactive Agg backend when none is chosen.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._impact import STATUS_NAMES, Outcome


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - an interactive session keeps its backend
            pass
    import matplotlib.pyplot as plt

    return plt


def plot_impact(outcome: Outcome, title: str = "", axes: Any = None):
    """Force–displacement loop F(h) and overlap h(t) of one impact, like the paper's Figs. 2–4.

    `outcome` must carry a trajectory (`impact(..., trajectory=True)`). Units: nm, nN, ns.
    Returns the matplotlib figure.
    """
    if outcome.trajectory is None:
        raise ValueError("outcome has no trajectory: call impact(..., trajectory=True)")
    plt = _pyplot()
    traj = outcome.trajectory.trimmed()
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    else:
        fig = axes[0].figure
    ax_f, ax_t = axes
    ax_f.plot(traj.h * 1e9, traj.force * 1e9, lw=1.2)
    ax_f.axhline(0, color="0.6", lw=0.6)
    ax_f.axvline(0, color="0.6", lw=0.6)
    ax_f.set_xlabel("overlap h (nm)")
    ax_f.set_ylabel("normal force F (nN)")
    ax_f.set_title("force–displacement")
    ax_t.plot(traj.t * 1e9, traj.h * 1e9, lw=1.2)
    ax_t.axhline(0, color="0.6", lw=0.6)
    ax_t.set_xlabel("time t (ns)")
    ax_t.set_ylabel("overlap h (nm)")
    status = STATUS_NAMES.get(int(np.asarray(outcome.status)), "?")
    ax_t.set_title(f"{status}, e = {float(np.asarray(outcome.restitution)):.4f}")
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig, path: str) -> None:
    """Save and close a figure."""
    fig.savefig(path, dpi=130)
    _pyplot().close(fig)
