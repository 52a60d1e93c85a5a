r"""Figures (matplotlib, imported lazily): an impact's force and overlap, the comparison of laws,
a restitution fit, and the helpers the paper's figures share.
"""

from ._impact import plot_impact as plot_impact
from ._studies import plot_comparison as plot_comparison
from ._studies import plot_fig5 as plot_fig5
from ._studies import plot_fit as plot_fit
from ._style import loop_axes as loop_axes
from ._style import pyplot as pyplot
from ._style import save_figure as save_figure
