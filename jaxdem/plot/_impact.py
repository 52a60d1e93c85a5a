"""The figure of one impact: its force–displacement loop F(h) and overlap h(t) (the paper's Figs. 2–4)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..integrate import STATUS_NAMES
from ..studies import Outcome
from ._style import loop_axes, pyplot


def plot_impact(outcome: Outcome, title: str = "", axes: Any = None):
    """Force–displacement loop F(h) and overlap h(t) of one impact, like the paper's Figs. 2–4.

    `outcome` must carry a trajectory (`impact(..., trajectory=True)`). Units: nm, nN, ns.
    Returns the matplotlib figure.
    """
    if outcome.trajectory is None:
        raise ValueError("outcome has no trajectory: call impact(..., trajectory=True)")
    plt = pyplot()
    traj = outcome.trajectory.trimmed()
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    else:
        fig = axes[0].figure
    ax_f, ax_t = axes
    ax_f.plot(traj.h * 1e9, traj.force * 1e9, lw=1.2)
    loop_axes(ax_f, "force–displacement")
    ax_t.plot(traj.t * 1e9, traj.h * 1e9, lw=1.2)
    ax_t.axhline(0, color="0.6", lw=0.6)
    ax_t.set_xlabel("time t (ns)")
    ax_t.set_ylabel("overlap h (nm)")
    status = STATUS_NAMES.get(int(np.asarray(outcome.status)), "?")
    ax_t.set_title(f"{status}, e = {float(np.asarray(outcome.restitution)):.4f}")
    if title:
        fig.suptitle(title)
    return fig
