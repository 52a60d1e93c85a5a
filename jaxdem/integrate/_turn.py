r"""The turning point of a contact found stuck while it is still loading: the motion continued
along the loading curve, with the overlap as the independent variable.

The stuck criterion decides an impact before its turning point when the energy left cannot
carry the particle out of the range (docs/model.md §3); its largest overlap lies ahead. On
the loading curve the motion $m\ddot x = -(F_{cons}(x) + F_{diss}(x, \dot x))$ with
$\dot x > 0$ is, in $E = \tfrac12\dot x^2$ as a function of $x$,

$$\frac{dE}{dx} = -\frac{F_{cons}(x) + F_{diss}\big(x, \sqrt{2E}\big)}{m},$$

finite everywhere; the turn is its first zero, which lies where $F_{cons} \ge 0$ (short of
that the attraction still pulls the particle in, and $dE/dx > 0$ at $E = 0$). The march:

- Dormand & Prince's 5(4) steps in $w$, $x = x_0 + (x_{end} - x_0)w^2$ (graded towards the
  start, where Tsuji's $x^{1/4}$ is singular if the contact has just begun), from the stuck
  state to the law's bound on the turn $x_{end}$ (`ContactModel.extent`), their length chosen
  by the pair's error estimate to `TOLERANCE` of the scale of $E$ (no tighter than the
  float's rounding allows), never across the point where the law changes
  (`ContactModel.continue_loading`: the yield point, where the printed yield law's force
  jumps);
- a step through the zero of $E$ is not taken but divided by `REFINE`; the zero is the Newton
  step $E/(-dE/dw)$ from the step's start, where $E > 0$ (E is linear in $x$ near an ordinary
  turn), and the march ends once the step is below `PRECISION`;
- a particle still pulled in whose speed the damping relaxes over a small part of a step
  (`CREEP`), with damping and pull in balance, creeps: $E$ is then slaved to
  $(F_{cons}/c)^2/2$ and falls to 0 with it at the first zero of $F_{cons}$ ahead, the
  equilibrium, which it approaches in time without ever turning (the supremum of its
  overlap); the march goes on along $F_{cons}$'s sign, its zero located by the chord.

Against an independent integration in time (scipy's Radau; `tests/test_jkr_dmt_robust.py`):
within 4e-7 where the particle turns, at the equilibrium where it creeps. Units: the law's own
(internal) ones; at most `ITERATIONS` steps, a while loop that ends when every lane has its
turn; differentiable in both modes (`_turning_point_jvp`), for one lane or lanes of one shape.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp

Array = jax.Array

#: The longest step: this many across the interval from the stuck state to the bound.
STEPS = 16
#: The factor by which a step that overshoots its zero is divided.
REFINE = 8.0
#: The relaxation of the speed within a step (the step over the damping's relaxation length)
#: beyond which a particle still pulled in is taken to creep.
CREEP = 16.0
#: The error allowed in a step, relative to the scale of E on the interval.
TOLERANCE = 1e-8
#: The step (in w) within which a turn is located: the march ends there.
PRECISION = 1e-6
#: The iterations in all (the march, the refinements, and the creep's own march).
ITERATIONS = 128


#: Dormand & Prince's 5(4) pair (1980): the stages' coefficients (row 7: the order-5 weights,
#: the last stage at the step's end), the nodes, and the order-5 minus order-4 weights (the
#: error estimate).
_DP_A = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0, 0.0),
    (44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0, 0.0),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0, 0.0),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0, 0.0),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
)
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_DP_ERROR = tuple(
    b - b4
    for b, b4 in zip(
        _DP_A[6],
        (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40),
        strict=True,
    )
)


#: The least error and tolerance the step control takes (a normal float32 too).
_FLOOR = 1e-30


def _sqrt(x: Array) -> Array:
    """sqrt(max(x, 0)) with a finite derivative at and below 0."""
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def turning_point(model: Any, phase, x, v, memory, coeffs, x_end) -> Array:
    r"""The state at which a contact loading from `(phase, x, v >= 0, memory)` turns, or the
    equilibrium it creeps to, in $[x, x_{end}]$ ($x_{end}$ an upper bound on it, and the
    answer if none is found before it; module docstring). Internal units of `model` (a
    `jaxdem.contact.ContactModel` that is `loading` in `phase`)."""
    return _turning_point(model, phase, x, v, memory, coeffs, x_end)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _turning_point(model, phase, x, v, memory, coeffs, x_end):
    """The march as a while loop: it stops where every lane has its turn."""
    return _march(model, phase, x, v, memory, coeffs, x_end, early=True)


@_turning_point.defjvp
def _turning_point_jvp(model, primals, tangents):
    """The derivative of the march run to its full `ITERATIONS` (a loop of fixed length, which
    reverse mode can transpose; the values are the while loop's: a lane that has its turn
    stays put)."""
    return jax.jvp(lambda *a: _march(model, *a, early=False), primals, tangents)


def _march(model: Any, phase, x, v, memory, coeffs, x_end, early: bool) -> Array:
    mass = model.mass(coeffs)
    span = jnp.maximum(x_end - x, 0.0)
    # The march is uniform in w, x = x0 + span w^2 (w in [0, 1]): graded towards the start,
    # where the Tsuji damping's x^(1/4) is singular if the contact has just begun.
    scale = jnp.where(span > 0, span, 1.0)

    def at(w):
        return x + span * w**2

    change = model.continue_loading(phase, x, memory, coeffs)[2]
    ahead = (change > x) & (change < x_end)  # (the `where`: no inf in a derivative)
    w_change = _sqrt((jnp.where(ahead, change, x + scale) - x) / scale)

    def forces(w, e):
        y = at(w)
        ph, mem, _ = model.continue_loading(phase, y, memory, coeffs)
        return model.forces(ph, y, _sqrt(2.0 * e), mem, coeffs)

    def rate(w, e):  # dE/dw, and the forces
        f_cons, f_diss = forces(w, e)
        return -(f_cons + f_diss) / mass * 2.0 * span * w, f_cons, f_diss

    def dormand_prince(w, e, h):
        """One Dormand-Prince 5(4) step: E at w + h (order 5), its error (the order-4
        difference), the least E a stage saw, and the forces at w and at w + h (the first
        and the last stage). The stages run in a loop, one call of the law for all seven."""
        a, c = jnp.asarray(_DP_A, e.dtype), jnp.asarray(_DP_C, e.dtype)

        def stage(i, carry):
            k, least, f, d = carry
            e_i = e + h * jnp.tensordot(a[i], k, axes=1)
            k_i, f_i, d_i = rate(w + c[i] * h, e_i)
            first, last = i == 0, i == 6
            f = (jnp.where(first, f_i, f[0]), jnp.where(last, f_i, f[1]))
            d = jnp.where(first, d_i, d)
            return k.at[i].set(k_i), jnp.minimum(least, e_i), f, d

        zero = jnp.zeros_like(e)
        k = jnp.zeros((7, *jnp.shape(e)), e.dtype)
        k, least, (f_now, f_next), d_now = jax.lax.fori_loop(
            0, 7, stage, (k, e, (zero, zero), zero)
        )
        e_next = e + h * jnp.tensordot(a[6], k, axes=1)
        error = jnp.abs(h * jnp.tensordot(jnp.asarray(_DP_ERROR, e.dtype), k, axes=1))
        return e_next, error, jnp.minimum(least, e_next), f_now, f_next, d_now, k[0]

    e0 = 0.5 * jnp.maximum(v, 0.0) ** 2
    # The absolute tolerance on E: TOLERANCE of its scale, the kinetic energy and the work of
    # the force at the start over the interval.
    f0 = forces(0.0 * span, 0.0 * span)[0]
    # (in float32 no tighter than its rounding allows: 64 eps, 8e-6)
    least = max(TOLERANCE, 64.0 * float(jnp.finfo(jnp.result_type(e0, span)).eps))
    tol = least * (e0 + jnp.abs(f0) * span / mass)
    coarse = 1.0 / STEPS

    def body(carry):
        w, e, h, turn, creep, done, held, i = carry
        # Not across the law's change, not past the bound.
        room = jnp.where(w < w_change, w_change, 1.0) - w
        step = jnp.maximum(jnp.minimum(h, room), 0.0)
        e_next, error, least, f_now, f_next, d_now, slope = dormand_prince(w, e, step)
        pulled = f_now < 0.0
        # (A step through the turn is refined whatever its error; short of the equilibrium a
        # stage below E = 0 is the step's error, not a turn.)
        accurate = (error <= tol) | ((least <= 0.0) & ~pulled)
        # Where the march overshoots: E (moving) or F_cons (creeping) through zero.
        over = jnp.where(creep, f_next >= 0.0, accurate & (least <= 0.0)) & ~done
        # Still pulled in, the particle creeps once the damping relaxes its speed over a small
        # part of a step (the steps would follow that relaxation, not the motion): E is
        # slaved to (F_cons/c)^2/2, and the creep ends at the first zero of F_cons ahead.
        # (The relaxation rate in w: c / (m sqrt(2E)) dx/dw, with c sqrt(2E) = F_diss.)
        moving = e > 0.0
        relax = d_now * span * jnp.maximum(w, coarse) / (mass * jnp.where(moving, e, 1.0))
        balanced = jnp.abs(d_now) <= 2.0 * jnp.abs(f_now)  # (E within 4 times its slaved value)
        quick = jnp.where(moving, (relax * coarse > CREEP) & balanced, True)
        to_creep = ~creep & pulled & (quick | (over & (f_next < 0.0))) & ~done
        found = over & ~to_creep
        # The zero within the step: moving, the Newton step from w, E / (-dE/dw) (E is linear
        # near an ordinary turn; from w, where E > 0, whose derivatives are those of the
        # motion, not of a stage past the turn); creeping, the chord of F_cons.
        fall = jnp.where(creep, (f_next - f_now) / jnp.where(step > 0, step, 1.0), -slope)
        top = jnp.where(creep, -f_now, e)
        zero = w + top / jnp.where(found & (fall > 0), fall, 1.0)
        turn = jnp.where(found, jnp.clip(zero, w, w + step), turn)
        take = ~done & ~over & (accurate | creep) & ~to_creep
        w = jnp.where(take, w + step, w)
        e = jnp.where(take, jnp.where(creep, 0.0, e_next), e)
        # (after a rejected step the next does not grow: the error of a stiff step jumps)
        most = jnp.where(held, 1.0, 4.0)
        # (The steps carry their derivatives: the sensitivity of E is singular at the turn,
        # like Tsuji's E^(1/2), and only the whole computation's derivative is the turn's.)
        # (in logarithms with a floor: every partial derivative finite, in reverse mode too)
        ratio = jnp.log(jnp.maximum(tol, _FLOOR)) - jnp.log(jnp.maximum(error, _FLOOR))
        grow = jnp.clip(0.9 * jnp.exp(0.2 * ratio), 0.2, most)
        adapted = jnp.where(creep, h, jnp.minimum(step * grow, coarse))
        h = jnp.where(to_creep, coarse, jnp.where(over, step / REFINE, adapted))
        creep = creep | to_creep
        # Done at the bound, or with the turn located within PRECISION (in w).
        done = done | (take & (w >= 1.0)) | (found & (h <= PRECISION))
        return w, e, h, turn, creep, done, ~take & ~done, i + 1

    shape = jnp.shape(span)
    false = jnp.zeros(shape, dtype=bool)
    one = jnp.ones(shape, x.dtype)
    start = (0.0 * one, e0 * one, coarse * one, one, false, span <= 0, false, 0)
    if early:
        end = jax.lax.while_loop(lambda c: (c[7] < ITERATIONS) & ~jnp.all(c[5]), body, start)
    else:
        end = jax.lax.fori_loop(0, ITERATIONS, lambda _, c: body(c), start)
    turn = end[3]
    return at(jnp.clip(turn, 0.0, 1.0))
