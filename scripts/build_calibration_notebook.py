"""Build notebooks/calibration.ipynb (saved without outputs). Run: python scripts/build_calibration_notebook.py"""

import nbformat as nbf

cells = [
    nbf.v4.new_markdown_cell(
        "# Calibration: the damping factor from restitution, and a curve fit\n\n"
        "DEM users rarely know the Tsuji damping factor $\\alpha_d$; they know a restitution "
        "coefficient $\\xi$, or a measured curve $e(v_0)$. jaxdem differentiates the whole "
        "impact (the jitted Gear integration) and turns the inverse problem into a gradient "
        "descent with optax.\n\n"
        "Set `JAXDEM_SMOKE=1` for a quick run (CI does)."
    ),
    nbf.v4.new_code_cell(
        "import os\n\n"
        "import jax\n\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "import matplotlib.pyplot as plt\n"
        "import numpy as np\n\n"
        "import jaxdem\n\n"
        "SMOKE = os.environ.get('JAXDEM_SMOKE') == '1'"
    ),
    nbf.v4.new_markdown_cell(
        "## The paper's table, forwards: $\\alpha_d \\to \\xi$\n\n"
        "Without adhesion, Hertz + Tsuji damping has a velocity-independent restitution, known "
        "exactly (Antypov & Elliott 2011): $\\alpha_d = -\\sqrt5\\ln e/\\sqrt{\\ln^2e+\\pi^2}$. "
        "The paper chose $\\alpha_d$ = 0.2 … 0.5 to give $\\xi \\approx$ 0.76 / 0.65 / 0.56 / 0.48."
    ),
    nbf.v4.new_code_cell(
        "paper = {0.2: 0.76, 0.3: 0.65, 0.4: 0.56, 0.5: 0.48}\n"
        "alphas = np.array(list(paper))\n"
        "no_adhesion = jaxdem.limestone(adhesion_force=0.0)\n"
        "e_sim = np.asarray(jaxdem.impact(no_adhesion._replace(alpha_d=alphas), 1.0, 'elastic').restitution)\n"
        "e_exact = np.asarray(jaxdem.restitution_from_damping(alphas))\n"
        "print(f\"{'alpha_d':>8} {'paper xi':>9} {'jaxdem e':>10} {'exact e':>10} {'|diff|':>9}\")\n"
        "for a, es, ee in zip(alphas, e_sim, e_exact):\n"
        "    print(f'{a:8.2f} {paper[a]:9.2f} {es:10.6f} {ee:10.6f} {abs(es - ee):9.1e}')"
    ),
    nbf.v4.new_markdown_cell(
        "## … and backwards: $\\xi \\to \\alpha_d$ by gradient descent\n\n"
        "`calibrate_damping` minimises $(\\ln e(\\alpha_d) - \\ln \\xi)^2$ with `optax.lbfgs`; "
        "many targets go in one vmapped call."
    ),
    nbf.v4.new_code_cell(
        "targets = np.array([0.48, 0.56, 0.65, 0.76] + ([] if SMOKE else [0.05, 0.2, 0.9, 0.99]))\n"
        "fit = jaxdem.calibrate_damping(targets, no_adhesion, v0=1.0, model='elastic')\n"
        "exact = np.asarray(jaxdem.damping_from_restitution(targets))\n"
        "print(f\"{'xi':>6} {'fitted alpha_d':>15} {'exact':>10} {'|diff|':>9} {'iterations':>10}\")\n"
        "for t, a, x, n in zip(targets, np.asarray(fit.alpha_d), exact, np.asarray(fit.iterations)):\n"
        "    print(f'{t:6.2f} {a:15.8f} {x:10.8f} {abs(a - x):9.1e} {int(n):10d}')\n"
        "assert np.all(np.abs(np.asarray(fit.alpha_d) - exact) < 1e-4)"
    ),
    nbf.v4.new_markdown_cell(
        "## A restitution curve with adhesion and plasticity\n\n"
        "Synthetic 'measurements' of $e(v_0)$ for limestone at $R_{eff}$ = 0.3 µm "
        "(elastic-plastic, $\\alpha_d$ = 0.3, the paper's $F_{h0}$ and $p_f$), with 1 % noise. "
        "`fit_restitution_curve` recovers $(\\alpha_d, F_{h0}, p_f)$ from a wrong start and gives "
        "Gauss–Newton uncertainties."
    ),
    nbf.v4.new_code_cell(
        "truth = jaxdem.limestone(alpha_d=0.3)\n"
        "v0 = np.geomspace(0.06, 5.0, 10)\n"
        "e_true = np.asarray(jaxdem.impact(truth, v0, 'elastic-plastic').restitution)\n"
        "e_data = e_true * (1 + 0.01 * np.random.default_rng(1).standard_normal(v0.size))\n"
        "start = jaxdem.limestone(alpha_d=0.2, adhesion_force=-2.0e-9, yield_strength=400e6)\n"
        "cf = jaxdem.fit_restitution_curve(v0, e_data, start, 'elastic-plastic', relative=True)\n"
        "true_values = [0.3, -2.64e-9, 300e6]\n"
        "for name, val, err, t in zip(cf.names, cf.values, cf.std, true_values):\n"
        "    print(f'{name:15s} {val: .5g} +- {err:.2g}   (truth {t:g}, {abs(val - t) / err:.1f} sigma)')"
    ),
    nbf.v4.new_code_cell(
        "fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)\n"
        "ax1.semilogy(cf.history, 'o-')\n"
        "ax1.set_xlabel('L-BFGS iteration')\n"
        "ax1.set_ylabel('loss')\n"
        "ax1.set_title('loss history')\n"
        "vv = np.geomspace(v0[0], v0[-1], 8 if SMOKE else 40)\n"
        "e_fit = np.asarray(jaxdem.impact(cf.params, vv, 'elastic-plastic').restitution)\n"
        "ax2.semilogx(v0, e_data, 'ko', label='data (1 % noise)')\n"
        "ax2.semilogx(vv, e_fit, '-', label='fit')\n"
        "ax2.set_xlabel('impact velocity $v_0$ (m/s)')\n"
        "ax2.set_ylabel('restitution e')\n"
        "ax2.legend()\n"
        "ax2.set_title('fitted curve')\n"
        "plt.show()"
    ),
]
if __name__ == "__main__":
    from notebook_builder import write_notebook

    print(f"wrote {write_notebook(cells, 'calibration.ipynb').name}")
