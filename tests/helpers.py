"""Shared tolerances, grids and an independent numpy transcription of the paper's force law.

The numpy functions below are written from the paper (eqs. 3-13) and docs/model.md, not from
jaxdem's code, so tests can check jaxdem against them.
"""

from __future__ import annotations

import math

import numpy as np

ALPHAS = np.round(np.arange(0.1, 0.81, 0.1), 10)
PAPER_TABLE = {0.2: 0.76, 0.3: 0.65, 0.4: 0.56, 0.5: 0.48}
V_MM_PER_MIN = 1e-3 / 60.0
#: The parameters whose derivatives are checked against central differences.
DIFFERENTIATED = (
    "alpha_d",
    "youngs_modulus",
    "adhesion_force",
    "separation",
    "yield_strength",
    "kappa_p",
    "r_eff",
)


def antypov_elliott_restitution(alpha):
    """Invert alpha = -sqrt(5) ln e / sqrt(ln^2 e + pi^2) (Antypov & Elliott 2011)."""
    alpha = np.asarray(alpha, float)
    return np.exp(-math.pi * alpha / np.sqrt(5.0 - alpha**2))


def si_constants(p):
    """E_eff, K, m_eff, h_Y, k_pl, c (=pi R p_f kappa_p) of a jaxdem.Params, from eqs. 4, 5, 11, 13."""
    g = {k: float(np.asarray(getattr(p, k))) for k in p._fields}
    e_eff = g["youngs_modulus"] / (2 * (1 - g["poisson_ratio"] ** 2))
    k = 4.0 / 3.0 * e_eff * math.sqrt(g["r_eff"])
    m = g["mass_factor"] * 4.0 / 3.0 * math.pi * g["density"] * g["r_eff"] ** 3
    r, pf, kp, ka = g["r_eff"], g["yield_strength"], g["kappa_p"], g["kappa_a"]
    h_y = r * (3 * math.pi * pf * (ka - kp) / (2 * e_eff)) ** 2
    return dict(
        e_eff=e_eff,
        K=k,
        m=m,
        h_y=h_y,
        k_pl=math.pi * r * pf * (ka - kp),
        c=math.pi * r * pf * kp,
        f_h0=g["adhesion_force"],
        a=-g["separation"],
    )


def np_loading_force(h, c):
    """First loading, continuous yield law: F_h0 + K h^1.5 (h <= h_Y) or K h_Y^1.5 + k_pl (h - h_Y)."""
    h = np.asarray(h, float)
    el = c["K"] * np.clip(h, 0, None) ** 1.5
    pl = c["K"] * c["h_y"] ** 1.5 + c["k_pl"] * (h - c["h_y"])
    return c["f_h0"] + np.where(h > c["h_y"], pl, el)


def np_jump_in(h, c):
    """Eq. 8: F_h0 a^2/(a + h)^2 for a <= h <= 0."""
    a = c["a"]
    return c["f_h0"] * a**2 / (a + h) ** 2


def np_detachment(s, h_a, c):
    """Eq. 10 with s = h - h_A in [a, 0]."""
    a = c["a"]
    return -c["c"] * h_a * abs(a) ** 3 / np.abs(a + s) ** 3 + c["f_h0"] * a**2 / (a + s) ** 2


def np_h_a(h_u, c):
    """Solve F_load(h_U) = F_h0 - c h_A + K (h_U - h_A)^1.5 for h_A by bisection (float64)."""
    if h_u <= c["h_y"]:
        return 0.0
    target = np_loading_force(h_u, c)
    lo, hi = 0.0, h_u
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = c["f_h0"] - c["c"] * mid + c["K"] * (h_u - mid) ** 1.5 - target
        lo, hi = (mid, hi) if f > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def np_turning_energy(h_u, c):
    """G(h_U): the energy of a particle at rest at the turning point h_U on the branch the turn
    creates, from that branch's range edge. The integral of eq. 10 over the detachment range is
    F_h0 |a|/2 - 3 c h_A |a|/8; along the unloading curve (eq. 9) F_A z^2 + 2/5 K z^5, with
    z^2 = h_U - h_A and F_A = F_h0 - c h_A."""
    h_a = np_h_a(h_u, c)
    a = abs(c["a"])
    z2 = h_u - h_a
    f_a = c["f_h0"] - c["c"] * h_a
    return c["f_h0"] * a / 2 - 3 * c["c"] * h_a * a / 8 + f_a * z2 + 0.4 * c["K"] * z2**2.5
