r"""The normal contact law of Jasevičius, Kačianauskas & Tomas (2009), eqs. 2–13.

Sign convention (the paper's): the overlap $h > 0$ is compression, $h < 0$ a gap; a compressive
(repulsive) force is positive, tension (attraction) negative. $a_{F0} = -|a_{F0}| < 0$.

The functions below work in any consistent unit system: they take the coefficients of
`ContactLaw`, which `contact_law` builds in SI and `scaled_law` in the dimensionless units the
integrator uses (lengths in $|a_{F0}|$, forces in $K|a_{F0}|^{3/2}$, mass $m^{eff}$).

Every branch is finite for every input, and so is its gradient: powers are taken of
`where`-guarded arguments (the double-`where` trick), because under `vmap` every branch of a
`where`/`lax.cond` is evaluated and a NaN in an unused one would still poison gradients.

Decisions taken where the paper is ambiguous (docs/model.md §2), each a named option of
`jaxdem.TomasModel` (the contact model of this law, `jaxdem.contact._tomas`) that the equations
read from `TomasOptions`:

- `yield_law="continuous"` (default): $F_{spring} = K h_Y^{3/2} + k_{pl}(h - h_Y)$ beyond yield.
  With eq. 11 as printed, eq. 13's $F = k_{pl}h$ is exactly half the Hertz force at $h_Y$ for every
  parameter set, so the printed law (`yield_law="printed"`) drops the force by 50 % at yield.
- `damping_overlap="elastic"` (default): damping acts on the elastic overlap while the surfaces
  touch, $h^{1/4}$ on first loading and $(h-h_A)^{1/4}$ on unloading/reloading, and not in the
  detachment range. `damping_overlap="total"` is eq. 7 as printed, $h^{1/4}$ for every $h > 0$,
  which keeps damping in $0 < h < h_A$ after the particle has left the deformed contact.

This module holds the coefficients, the equations and the phases with their forces and
history; the potentials and the stuck criterion built on them are in `_tomas_energy`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._params import (
    Params,
    adhesion_limit_slope,
    effective_mass,
    hertz_stiffness,
    plastic_stiffness,
    yield_overlap,
)
from ._model import Scales

Array = jax.Array

# The phases of one contact: the pieces on which the force is a smooth function of (h, hdot).
RANGE = 0  #: in the attraction range, not touching: jump-in (eq. 8) or detachment (eq. 10)
LOADING = 1  #: first loading, elastic (Hertz, eq. 3)
YIELDING = 2  #: first loading beyond $h_Y$, elastic-plastic (eq. 13)
UNLOADING = 3  #: unloading/reloading below $h_U$, Hertz anchored at $h_A$ (eq. 9)
APART = 4  #: beyond the attraction range: no force
PHASE_NAMES = ("range", "loading", "yielding", "unloading", "apart")

#: $h_{max}/R^{eff}$ beyond which an impact leaves the assumptions of Hertz' and Tomas' laws.
#: Both are small-strain laws: Hertz' theory needs a contact radius $a = (R^{eff}h)^{1/2}$ small
#: against $R^{eff}$; at $h = 0.1R^{eff}$, $a/R^{eff} = 0.32$, where the Hertz force is already
#: a few per cent off finite-element results for elastic spheres. Impacts beyond it are
#: computed as the law says and marked (`Outcome.valid`).
SMALL_STRAIN_LIMIT = 0.1

YIELD_LAWS = ("continuous", "printed")
DAMPING_OVERLAPS = ("elastic", "total")


class TomasOptions(NamedTuple):
    """The options of the law that its equations read: `plastic` (`False` for the paper's
    elastic model: no yield, $h_A = 0$), `yield_law` (one of `YIELD_LAWS`) and
    `damping_overlap` (one of `DAMPING_OVERLAPS`), as the module docstring describes them.

    `jaxdem.TomasModel.law_options` builds them; the equations read only these three fields,
    so a `jaxdem.TomasModel`, which has them, may be passed in their place.
    """

    plastic: bool = True
    yield_law: str = "continuous"
    damping_overlap: str = "elastic"


class ContactLaw(NamedTuple):
    r"""The coefficients of the force law, in one consistent unit system.

    `stiffness` $K$ (eq. 4), `mass` $m^{eff}$, `adhesion_force` $F_{h0} \le 0$, `separation`
    $|a_{F0}| > 0$, `limit_slope` $\pi R p_f\kappa_p$ (eq. 9), `plastic_stiffness`
    $k_{pl} = \pi R p_f(\kappa_A-\kappa_p)$ (eq. 13), `yield_overlap` $h_Y$ (eq. 11), `alpha_d`.
    """

    stiffness: Array
    mass: Array
    adhesion_force: Array
    separation: Array
    limit_slope: Array
    plastic_stiffness: Array
    yield_overlap: Array
    alpha_d: Array


class ContactHistory(NamedTuple):
    r"""The memory of a contact: largest overlap $h_U$ (m), detachment overlap $h_A$ (m), yielded.

    $h_A$ is where the unloading curve from $h_U$ meets the adhesion-limit line (eq. 9); it is 0
    until the contact has yielded.
    """

    h_u: Array
    h_a: Array
    yielded: Array

    @classmethod
    def fresh(cls, like: Array) -> ContactHistory:
        """No contact yet: $h_U = h_A = 0$, not yielded."""
        zero = jnp.zeros_like(like)
        return cls(zero, zero, jnp.zeros(jnp.shape(like), dtype=bool))


def contact_law(params: Params) -> ContactLaw:
    """The coefficients of the force law in SI, from the parameter pytree (eqs. 4, 5, 9, 11, 13)."""
    return ContactLaw(
        stiffness=hertz_stiffness(params),
        mass=effective_mass(params),
        adhesion_force=jnp.asarray(params.adhesion_force),
        separation=jnp.asarray(params.separation),
        limit_slope=adhesion_limit_slope(params),
        plastic_stiffness=plastic_stiffness(params),
        yield_overlap=yield_overlap(params),
        alpha_d=jnp.asarray(params.alpha_d),
    )


def scaled_law(law: ContactLaw) -> tuple[ContactLaw, Scales]:
    r"""The law in internal units: $|a_{F0}| = 1$, $K = 1$, $m^{eff} = 1$; and those units in SI.

    Lengths are measured in $|a_{F0}|$ (the overlaps of interest are 0.01–100 of it), forces in
    $K|a_{F0}|^{3/2}$, time in $T = (m^{eff}|a_{F0}|/F)^{1/2}$. In these units the damping
    coefficient $\alpha_d\sqrt{m K}$ is $\alpha_d$, and float32 keeps its accuracy.
    """
    length = law.separation
    force = law.stiffness * length**1.5
    time = jnp.sqrt(law.mass * length / force)
    one = jnp.ones_like(length)
    scaled = ContactLaw(
        stiffness=one,
        mass=one,
        adhesion_force=law.adhesion_force / force,
        separation=one,
        limit_slope=law.limit_slope * length / force,
        plastic_stiffness=law.plastic_stiffness * length / force,
        yield_overlap=law.yield_overlap / length,
        alpha_d=law.alpha_d,
    )
    return scaled, Scales(length, force, time, law.mass)


# ----------------------------------------------------------------------------------------------
# Safe powers: finite value and finite gradient for every input.


def _positive_power(x: Array, p: float) -> Array:
    """$x^p$ for $x > 0$ and 0 otherwise, with a finite gradient everywhere.

    The powers the law needs (1/4, 3/2, 5/2) are built from square roots, which are much
    cheaper than `pow` on CPUs."""
    pos = x > 0
    safe = jnp.where(pos, x, jnp.ones_like(x))
    if p == 0.25:
        y = jnp.sqrt(jnp.sqrt(safe))
    elif p == 1.5:
        y = safe * jnp.sqrt(safe)
    elif p == 2.5:
        y = safe * safe * jnp.sqrt(safe)
    else:
        y = safe**p
    return jnp.where(pos, y, jnp.zeros_like(x))


def _safe_nonzero(x: Array) -> Array:
    return jnp.where(x == 0, jnp.ones_like(x), x)


def _cond(pred: Array, true_fun, false_fun, *operands):
    """`lax.cond` on a scalar `pred` whose branches give the same type (a lone value runs one
    branch; under `vmap` JAX runs both and selects, so both must be finite for every input);
    otherwise (arrays, or branches that promote differently) `where` over both."""
    if jnp.ndim(pred) == 0:
        types = [jax.eval_shape(f, *operands) for f in (true_fun, false_fun)]
        if len({(t.shape, t.dtype, t.weak_type) for t in types}) == 1:
            return jax.lax.cond(pred, true_fun, false_fun, *operands)
    return jnp.where(pred, true_fun(*operands), false_fun(*operands))


# ----------------------------------------------------------------------------------------------
# One function per equation.


def hertz_force(h: Array, stiffness: Array) -> Array:
    r"""Hertz elastic repulsion $F_{el} = K h^{3/2}$ for $h > 0$, 0 otherwise (eq. 3; N)."""
    return stiffness * _positive_power(h, 1.5)


def tsuji_damping(overlap: Array, hdot: Array, alpha_d: Array, mass: Array, stiffness: Array):
    r"""Tsuji dissipation $F_{diss} = \alpha_d\sqrt{m^{eff}K}\,h^{1/4}\dot h$ (eqs. 6–7; N).

    `overlap` is the elastic overlap the damping acts on (see `TomasOptions.damping_overlap`);
    zero for `overlap <= 0`. $\dot h > 0$ is approach, so the force opposes the motion.
    """
    return alpha_d * jnp.sqrt(mass * stiffness) * _positive_power(overlap, 0.25) * hdot


def jump_in_adhesion(h: Array, adhesion_force: Array, separation: Array) -> Array:
    r"""Van der Waals jump-in attraction $F_{h0}a_{F0}^2/(a_{F0}+h)^2$ for $a_{F0} \le h \le 0$ (eq. 8; N).

    Zero outside the range ($h < a_{F0}$). As printed the force steps from 0 to $F_{h0}/4$ at the
    range edge $h = a_{F0}$; jaxdem keeps that. Defined for $h \le 0$ (the gap side).
    """
    a = -separation
    inside = (h >= a) & (h <= 0)
    d = jnp.where(inside, a + h, a)  # a + h <= a < 0 inside the range
    return jnp.where(inside, adhesion_force * a**2 / d**2, jnp.zeros_like(h))


def adhesion_limit(h_a: Array, adhesion_force: Array, limit_slope: Array) -> Array:
    r"""Adhesion-limit line $F_A = F_{h0} - \pi R^{eff} p_f\kappa_p h_A$ (eq. 9; N)."""
    return adhesion_force - limit_slope * h_a


def range_adhesion(
    h: Array, h_a: Array, adhesion_force: Array, separation: Array, limit_slope: Array
) -> Array:
    r"""Eq. 10 as the smooth function it is on the attraction range, without the cut-off (N).

    The same expression as `detachment_adhesion`, continued analytically past both ends of the
    range $a_{F0} \le s \le 0$ (it is singular only at $s = |a_{F0}|$, far inside contact;
    $s$ is clipped to $|a_{F0}|/2$ to keep every input finite). This is the right-hand side of
    the *range phase* of an integration: a step (or a Runge–Kutta stage) that overshoots the
    event ending the phase then sees the same smooth law, not the cut-off at the range edge,
    whose step of $F_{h0}/4$ would spoil the step's order and its sensitivities.
    """
    a = -separation
    d = a + jnp.minimum(h - h_a, 0.5 * separation)  # <= a/2 < 0
    plastic = -limit_slope * h_a * separation**3 / jnp.abs(d) ** 3
    return plastic + adhesion_force * a**2 / d**2


def detachment_adhesion(
    h: Array, h_a: Array, adhesion_force: Array, separation: Array, limit_slope: Array
) -> Array:
    r"""Attraction in the detachment range, eq. 10 (N), with $s = h - h_A \in [a_{F0}, 0]$:

    $$F_{adh} = -\frac{\pi R^{eff} p_f\kappa_p h_A |a_{F0}|^3}{|a_{F0}+s|^3}
              + \frac{F_{h0}a_{F0}^2}{(a_{F0}+s)^2}.$$

    Continuous with $F_A$ (eq. 9) at $s = 0$; zero beyond the range ($s < a_{F0}$). With
    $h_A = 0$ it is the jump-in law, eq. 8. (`range_adhesion` is the same law without the
    cut-off, which the integrators use inside the range phase.)
    """
    s = h - h_a
    inside = (s >= -separation) & (s <= 0)
    f = range_adhesion(h, h_a, adhesion_force, separation, limit_slope)
    return jnp.where(inside, f, jnp.zeros_like(h))


def elastic_plastic_force(h: Array, plastic_stiffness: Array) -> Array:
    r"""Elastic-plastic spring force $F_{el-pl} = \pi R^{eff}p_f(\kappa_A-\kappa_p)h$ (eq. 13; N)."""
    return plastic_stiffness * h


def loading_spring(h: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""Spring force on the first-loading curve, eq. 12 (N).

    $K h^{3/2}$ up to $h_Y$ (eq. 3); beyond it (elastic-plastic model only) the continuous law
    $K h_Y^{3/2} + k_{pl}(h-h_Y)$ by default, or eq. 13 as printed, $k_{pl}h$
    (`yield_law="printed"`, which halves the force at $h_Y$).
    """
    elastic = hertz_force(h, law.stiffness)
    if not options.plastic:
        return elastic
    h_y = law.yield_overlap
    if options.yield_law == "continuous":
        plastic = hertz_force(h_y, law.stiffness) + law.plastic_stiffness * (h - h_y)
    else:
        plastic = elastic_plastic_force(h, law.plastic_stiffness)
    return jnp.where(h > h_y, plastic, elastic)


def detachment_overlap(h_u: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""$h_A$ (m): where the Hertz unloading curve from $h_U$ meets the adhesion limit (eq. 9).

    Continuity at the turning point U, $F_{load}(h_U) = F_A(h_A) + K(h_U-h_A)^{3/2}$, is, with
    $z = (h_U - h_A)^{1/2}$ and $c = \pi R p_f\kappa_p$,

    $$K z^3 + c z^2 = F_{spring}(h_U) + c\,h_U,$$

    a cubic with one positive root. It is solved by 8 Newton steps from the smaller of the upper
    bounds $(\cdot/K)^{1/3}$ and $(\cdot/c)^{1/2}$ (within a factor $2^{1/3}$ of the root; Newton
    then decreases monotonically on the convex cubic), which are differentiable. Below yield
    $h_A = 0$ exactly; the elastic model has $h_A = 0$ always.
    """
    if not options.plastic:
        return jnp.zeros_like(h_u)
    k, c = law.stiffness, law.limit_slope
    yielded = h_u > law.yield_overlap

    def solve(h_u):
        h = jnp.where(yielded, h_u, 2.0 * law.yield_overlap + 1.0)  # a safe value below yield
        rhs = loading_spring(h, law, options) + c * h
        z_hertz = jnp.cbrt(rhs / k)
        z_line = jnp.sqrt(rhs / _safe_nonzero(c))
        z = jnp.where(c > 0, jnp.minimum(z_hertz, z_line), z_hertz)

        def newton(_, z):
            f = k * z**3 + c * z**2 - rhs
            fp = 3.0 * k * z**2 + 2.0 * c * z
            return z - f / _safe_nonzero(fp)

        z = jax.lax.fori_loop(0, 8, newton, z)
        return jnp.where(yielded, jnp.clip(h - z**2, 0.0, h), jnp.zeros_like(h_u))

    return _cond(yielded, solve, jnp.zeros_like, h_u)


def unloading_force(h: Array, h_a: Array, law: ContactLaw) -> Array:
    r"""Elastic unloading/reloading curve $F = F_A + K(h-h_A)^{3/2}$, $h_A < h \le h_U$ (eq. 9; N)."""
    return adhesion_limit(h_a, law.adhesion_force, law.limit_slope) + hertz_force(
        h - h_a, law.stiffness
    )


# ----------------------------------------------------------------------------------------------
# Phases, the force of each phase and the history.


def phase_forces(
    phase: Array,
    h: Array,
    hdot: Array,
    history: ContactHistory,
    law: ContactLaw,
    options: TomasOptions,
) -> tuple[Array, Array]:
    r"""The conservative and the dissipative part of eq. 2, $(F_{spring}+F_{adh},\ F_{diss})$, in `phase`.

    Within one phase each part is a smooth function of $(h, \dot h)$ (away from $h = 0$, where the
    damping's $h^{1/4}$ starts). All branches are evaluated and selected with `jnp.select`.
    """
    h_a = history.h_a
    damp = lambda overlap: tsuji_damping(overlap, hdot, law.alpha_d, law.mass, law.stiffness)  # noqa: E731
    # In the range phase the law is eq. 10 continued smoothly past the range's ends (the phase's
    # events end it there; `normal_force` reads the phase off h, so it cuts off at the edge).
    f_range = range_adhesion(h, h_a, law.adhesion_force, law.separation, law.limit_slope)
    f_load = law.adhesion_force + loading_spring(h, law, options)
    f_unload = unloading_force(h, h_a, law)
    d_load = damp(h)
    if options.damping_overlap == "elastic":
        d_range = jnp.zeros_like(h)
        d_unload = damp(h - h_a)
    else:
        d_range = damp(h)
        d_unload = d_load
    zero = jnp.zeros_like(h)
    which = [phase == RANGE, (phase == LOADING) | (phase == YIELDING), phase == UNLOADING]
    f_cons = jnp.select(which, [f_range, f_load, f_unload], zero)
    f_diss = jnp.select(which, [d_range, d_load, d_unload], zero)
    return f_cons, f_diss


def contact_phase(
    h: Array, history: ContactHistory, law: ContactLaw, options: TomasOptions
) -> Array:
    """The phase of a state from the overlap and the history alone (for evaluating the law
    outside an integration; the integrator carries the phase and switches it at events)."""
    s = h - history.h_a
    loading_phase = jnp.where(options.plastic & (h > law.yield_overlap), YIELDING, LOADING)
    contact = jnp.where(h >= history.h_u, loading_phase, UNLOADING)
    return jnp.where(s < -law.separation, APART, jnp.where(s <= 0, RANGE, contact))


def advance_history(
    h: Array, history: ContactHistory, law: ContactLaw, options: TomasOptions
) -> ContactHistory:
    """The history after the overlap `h` was reached: $h_U \\leftarrow \\max(h_U, h)$, new $h_A$."""
    h_u = jnp.maximum(history.h_u, h)
    moved = h_u > history.h_u
    h_a = jnp.where(moved, detachment_overlap(h_u, law, options), history.h_a)
    yielded = history.yielded | (options.plastic & (h_u > law.yield_overlap))
    return ContactHistory(h_u, h_a, yielded)


def normal_force(
    h: Array,
    hdot: Array,
    history: ContactHistory,
    law: ContactLaw,
    options: TomasOptions,
) -> tuple[Array, ContactHistory]:
    r"""The normal contact force of eq. 2, $F = F_{spring} + F_{adh} + F_{diss}$ (N), and the new history.

    The phase is read off $h$ and the history (`contact_phase`): apart, attraction range
    (eqs. 8/10), first loading (eqs. 3, 12–13; this advances $h_U$ and $h_A$), or
    unloading/reloading (eq. 9).
    """
    new = advance_history(h, history, law, options)
    phase = contact_phase(h, history, law, options)
    f_cons, f_diss = phase_forces(phase, h, hdot, new, law, options)
    return f_cons + f_diss, new
