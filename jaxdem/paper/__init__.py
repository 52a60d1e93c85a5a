r"""The paper's experiments: Jasevičius, Kačianauskas & Tomas (2009), reproduced.

- `reproduce(out_dir)`: every figure and table of the paper with `REPORT.md` (`jaxdem
  reproduce`);
- `fig5_data(...)` and `plot_fig5(data)`: Fig. 5, the critical sticking velocity of both models
  against $R^{eff}$ — the one code path the report, `scripts/examples/fig5.py` and the notebook use;
- `ringing(params, v0)`: impacts continued past sticking, for Figs. 3–4;
- the paper's values: `V_SLOW`, `V_FAST` (2 mm/min, 2 m/min), `R_PAPER`, `PAPER_ALPHAS`,
  `PAPER_XI`, `MM_PER_MIN`;
- `chung_ooi_report(out_dir)`: the Chung & Ooi (2011) benchmark suite, tests 1–8, as figures
  and `REPORT.md` (`jaxdem reproduce --benchmark chung-ooi`); its materials, set-ups and
  closed forms are `jaxdem.paper._chung_ooi`.
"""

from ..plot import plot_fig5 as plot_fig5
from ._chung_ooi_report import chung_ooi_report as chung_ooi_report
from ._experiments import MM_PER_MIN as MM_PER_MIN
from ._experiments import PAPER_ALPHAS as PAPER_ALPHAS
from ._experiments import PAPER_XI as PAPER_XI
from ._experiments import R_PAPER as R_PAPER
from ._experiments import V_FAST as V_FAST
from ._experiments import V_SLOW as V_SLOW
from ._experiments import adhesive_equilibrium as adhesive_equilibrium
from ._experiments import fig5_data as fig5_data
from ._experiments import ringing as ringing
from ._reproduce import reproduce as reproduce
