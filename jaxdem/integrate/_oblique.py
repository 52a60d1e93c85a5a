r"""The oblique impact of a sphere on a flat target: Hertz–Tsuji normal force, a tangential law
(`jaxdem.contact`), rotation, and stick/slip as events of a hybrid system (docs/model.md §9).
The system (field, guards, start, jumps) is `jaxdem.integrate._oblique_field`; this module is
its diffrax chain of phases, `jaxdem.integrate._oblique_gear` its Gear solve (§9.11).

**Set-up and signs.** A sphere (radius $R$, mass $m$, moment of inertia $I = jmR^2$, $j = 0.4$
for a solid sphere) meets a flat target with normal approach speed $V_n > 0$, tangential
velocity $V_t$ of its centre along the axis $x$ and spin $\omega_0$; $\omega > 0$ is forward
rolling (top spin) for $V_t > 0$, so the contact point slips with $V_c = V_t - R\omega$. The
tangential force $F_t$ on the sphere acts along $x$ at the contact point:
$m\dot V_t = F_t$, $I\dot\omega = -RF_t$, hence $\dot V_c = (1 + 1/j)F_t/m = 3.5F_t/m$.

**Normal.** $m\ddot\delta = -F_n$, $F_n = K\delta^{3/2} + \alpha_d\sqrt{mK}\,\delta^{1/4}\dot\delta$
(Hertz, `jaxdem.contact.hertz_force`; Tsuji, `tsuji_damping`), $K = \tfrac43E^*R^{1/2}$, with
$\alpha_d$ from a restitution by `damping_from_restitution` (Antypov & Elliott 2011). The
normal force is not clipped (jaxdem's head-on law), so with damping it turns tensile shortly
before $\delta = 0$; the tangential contact ends there (the cap $\mu F_n$ reaches 0).

**Adhesive normal laws** (`ObliqueCoefficients.law`, `jaxdem.integrate._oblique_normal`;
docs/model.md §9.10): DMT ($K\delta^{3/2} - 2\pi wR$) and JKR (on its contact-radius coordinate
$u$ and clock $dt/ds = (4u^3 - 1)/3$, the field below being $dy/ds$), Tsuji damping on the
elastic part, Thornton's cap $\mu|F_{ne} + 2F_{po}|$ (never 0 in contact: no *free* mode), and a
*capture* guard after the turn, the mechanical energy less the escape energy: below 0 the
particle can never leave and the impact ends captured (`ObliqueEnd.stuck`).

**Modes** (the hybrid system's phases), with the stored tangential force $F_s$:

- *stick*: $\dot F_s = -k_tV_c + F_s c\,\dot a/a$ (`tangential_force_rate`), total force
  $F_t = F_s - \eta_tV_c$; it slips when $|F_t|$ reaches $\mu F_n$.
- *slip*: $F_t = -\sigma\mu F_n$ ($\sigma = \pm1$ the slip direction); it sticks again when the
  rate at which the stick law would change $|F_t|$ falls below the rate of the cap
  $\tfrac{d}{dt}\mu F_n$ — the continuous limit of the incremental capped update every DEM code
  uses (on loading this is Mindlin's micro-slip, re-sticking before $V_c = 0$).
- *free*: after $F_n$ reaches 0 (damped only), no tangential force until $\delta = 0$.

Each phase is one `diffrax.diffeqsolve` (Tsit5, PID control at `rtol = atol = 1e-10` in
float64, in units where $\delta_{max}$, $V_n$ and $m$ are 1) ended by a `diffrax.Event` on the
minimum of the phase's guards (so the earliest crossing wins), located by bisection of the last
step's dense output (`_locate`); the chain of phases is a `lax.while_loop`. The step-size
control never decides a transition, so the result does not depend on it beyond the tolerance.
Derivatives are those of the flow: each phase's tangent is the solve's tangent to the located
event time plus the implicit-function correction $\delta t^* = -(\nabla g\cdot\delta y +
\partial_pg\,\delta p)/(\nabla g\cdot f)$, as in `jaxdem.integrate._reference`. JAX cannot
transpose it through the chain's `while_loop`, so `jaxdem.integrate._columns.transposable`
wraps the solve: its rule contracts the Jacobian columns of the perturbed coefficients with
their tangents (linear in them), so forward and reverse mode, `jax.hessian` and `grad` of
`grad` all work (docs/model.md §9.4).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._runtime.traces import persistent_jit
from ._columns import transposable
from ._oblique_field import (
    LOCATED,
    LOCATED_32,
    ObliqueCoefficients,
    ObliqueEnd,
    _guards,
    _jump,
    _rhs,
    _start,
    _tie,
    in_lane_bucket,
    join_end,
    split_end,
)
from ._oblique_normal import potential

Array = jax.Array

#: Bound on the phases of one impact (stick/slip transitions, the turn, the end).
MAX_PHASES = 32
#: Bound on the steps of one phase's solve.
MAX_STEPS = 4096
#: Halvings of the event's step (`_locate`).
BISECTIONS = 64


# ----------------------------------------------------------------------------------------------
# One phase: diffrax to the first event, with the flow's derivative.


def _tolerance(dtype) -> float:
    return 1e-10 if jnp.finfo(dtype).bits >= 64 else 1e-6


def _located(dtype) -> float:
    """How far below zero a guard may be at a located event, for `dtype` (`LOCATED`)."""
    return LOCATED if jnp.finfo(dtype).bits >= 64 else LOCATED_32


def _diffeqsolve(y0, ctx, p, t1, event: bool):
    return _solve_field(lambda t, y, args: _rhs(y, *args), y0, ctx, p, t1, event)


def _solve_field(field, y0, ctx, p, t1, event: bool):
    """`field` (diffrax's `(t, y, args)`, `args = (ctx, p)`) from `y0` (a pytree) to `t1`,
    or to the first event of the phase's guards if `event` (for a `y0` of the state alone)."""
    import diffrax  # on first use: diffrax takes a third of a second to import

    dtype = jax.tree.leaves(y0)[0].dtype
    tol = _tolerance(dtype)
    ev = None
    if event:

        def cond(t, y, args, **kwargs):
            return jnp.min(_guards(y, *args))

        # The solve stops at the end of the step in which the minimum fell through zero;
        # `_locate` bisects that step's dense output.
        ev = diffrax.Event(cond, direction=False)
    return diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5(),
        t0=jnp.zeros((), dtype),
        t1=t1,
        dt0=None,
        y0=y0,
        args=(ctx, p),
        saveat=diffrax.SaveAt(t1=True, dense=event),
        stepsize_controller=diffrax.PIDController(rtol=tol, atol=tol),
        event=ev,
        adjoint=diffrax.ForwardMode(),
        max_steps=MAX_STEPS,
        throw=False,
    )


def _locate(sol, ctx: Array, p: ObliqueCoefficients) -> tuple[Array, Array]:
    """The first zero of the guards' minimum in the last step, by bisection of the dense
    output: the minimum is continuous, positive at the step's start and not at its end, but it
    has a kink where two guards cross within the step (a slip ending at the turn), on which
    Newton's method can land off the root. Returns the time and state at the bracket's upper
    end (the guard has fired there, by less than the resolution of the time)."""
    ts, n = sol.interpolation.ts, sol.interpolation.ts_size
    lo, hi = ts[jnp.maximum(n - 2, 0)], ts[n - 1]

    def bisect(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        above = jnp.min(_guards(sol.evaluate(mid), ctx, p)) > 0
        return jnp.where(above, mid, lo), jnp.where(above, hi, mid)

    _, hi = lax.fori_loop(0, BISECTIONS, bisect, (lo, hi))
    return hi, sol.evaluate(hi)


@jax.custom_jvp
def _phase(y0: Array, ctx: Array, p: ObliqueCoefficients, active: Array):
    """Integrate one phase to its first event: (duration, end state, guard index, hit).
    `active` False: a lane of a batch that has ended (its result is discarded by the
    `while_loop`): a token span, since its guards no longer change sign and its solve would
    run to `MAX_STEPS` on every later phase of the other lanes."""
    span = jnp.where(active, 1e3, 1e-6).astype(y0.dtype)  # contact lasts ~3 units
    sol = _diffeqsolve(y0, ctx, p, span, event=True)
    event = jnp.asarray(sol.event_mask)
    t_hit, y_hit = _locate(sol, ctx, p)
    t = jnp.where(event, t_hit, sol.ts[-1])
    y = jnp.where(event, y_hit, sol.ys[-1])
    g = _guards(y, ctx, p)
    # An event is where one guard reached zero and none is below it (else: not converged).
    hit = event & (jnp.min(g) > -_located(y.dtype))
    return t, y, _tie(g, y, jnp.argmin(g)), hit


@_phase.defjvp
def _phase_jvp(primals, tangents):
    y0, ctx, p, active = primals
    t, y, index, hit = _phase(y0, ctx, p, active)

    # The flow's tangent integrated as state beside it, so that the step control bounds its
    # error too (differentiating the primal's Runge-Kutta steps missed the sensitivity that
    # the Tsuji term's delta^(-3/4) concentrates at the contact's ends: d e/d alpha_d was 1e3
    # off at 60 degrees, docs/model.md §9.4).
    def field(t_, state, args):
        y_, dy_ = state
        return jax.jvp(lambda a, b, c: _rhs(a, b, c), (y_, ctx, p), (dy_, tangents[1], tangents[2]))

    (ys, dys) = jax.tree.map(
        lambda x: x[-1], _solve_field(field, (y0, tangents[0]), ctx, p, t, event=False).ys
    )

    def guard(y_, ctx_, p_):
        return _guards(y_, ctx_, p_)[index]

    _, dg = jax.jvp(guard, (ys, ctx, p), (dys, tangents[1], tangents[2]))
    f = _rhs(ys, ctx, p)
    _, gf = jax.jvp(lambda y_: guard(y_, ctx, p), (ys,), (f,))
    ok = hit & (gf != 0)
    dt = jnp.where(ok, -dg / jnp.where(ok, gf, 1.0), 0.0)
    zero = np.zeros((), dtype=jax.dtypes.float0)
    return (t, y, index, hit), (dt, dys + f * dt, zero, zero)


# ----------------------------------------------------------------------------------------------
# The chain of phases.


def _solve_chain(p: ObliqueCoefficients) -> ObliqueEnd:
    """The whole impact, dimensionless: the chain of phase solves (forward-mode derivatives)."""
    c0 = _start(p)

    def cond(c: ObliqueEnd):
        return ~c.done & c.ok & (c.k < MAX_PHASES)

    def body(c: ObliqueEnd) -> ObliqueEnd:
        dt, y, index, hit = _phase(c.y, c.ctx, p, cond(c))
        nxt = _jump(c, c.t + dt, y, index, p)
        return nxt._replace(ok=hit, k=c.k + 1)

    end = lax.while_loop(cond, body, c0)
    return end._replace(potential=potential(end.y[0], p))


_solve_split = transposable(lambda p: split_end(_solve_chain(p)))


def _solve_scaled(p: ObliqueCoefficients) -> ObliqueEnd:
    """`_solve_chain` with derivatives in both modes (`jaxdem.integrate._columns`: the Jacobian
    columns of the perturbed coefficients, by forward mode, contracted with their tangents)."""
    return join_end(*_solve_split(p))


def _solve_batch(p: ObliqueCoefficients) -> ObliqueEnd:
    """A batch (1-D fields) of `_solve_scaled`, its rule inside the `vmap`."""
    return jax.vmap(_solve_scaled)(p)


# Kept on disk once traced (`persistent_jit`, with `jaxdem.configure()`): tracing the chain of
# diffrax solves takes ~7 s in every new process, the run of a batch ~0.1 s.
_solve_scaled_jit = persistent_jit(_solve_scaled, outputs=(ObliqueEnd,))
_solve_batch_jit = persistent_jit(_solve_batch, outputs=(ObliqueEnd,))


def solve_oblique(p: ObliqueCoefficients) -> ObliqueEnd:
    """One impact (scalar fields), or a batch over the broadcast shape of the fields (one
    vmapped program: its lanes run together, padded to their lane bucket, `in_lane_bucket`)."""
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in p))
    if shape == ():
        return _solve_scaled_jit(p)
    flat = ObliqueCoefficients(*(jnp.broadcast_to(x, shape).reshape(-1) for x in p))
    # Traced by the caller (its jit, vmap or derivative), the batch is inlined into the caller's
    # program rather than called as a nested jit: JAX's linearisation of the nested jit fails
    # in `jax.hessian` of a batch (a `broadcast_in_dim` of the wrong rank, jax 0.10), the
    # inlined solve does not (docs/model.md §9.11).
    if any(isinstance(x, jax.core.Tracer) for x in flat):
        end = _solve_batch(flat)
    else:
        end = in_lane_bucket(_solve_batch_jit, flat)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), end)
