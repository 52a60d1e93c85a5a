"""What every figure shares: pyplot (Agg unless a backend is chosen), the axes of a
force–displacement loop, and saving a figure.

matplotlib is imported lazily: importing jaxdem never imports it.
"""

from __future__ import annotations


def pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - an interactive session keeps its backend
            pass
    import matplotlib.pyplot as plt

    return plt


def loop_axes(ax, title: str, legend: int | None = None) -> None:
    """Axes of a force–displacement loop: zero lines, overlap (nm) and force (nN) labels,
    the title and, with a font size, the legend."""
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_xlabel("overlap h (nm)")
    ax.set_ylabel("normal force F (nN)")
    ax.set_title(title)
    if legend is not None:
        ax.legend(fontsize=legend)


def save_figure(fig, path: str) -> None:
    """Save and close a figure."""
    fig.savefig(path, dpi=130)
    pyplot().close(fig)
