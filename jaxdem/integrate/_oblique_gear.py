r"""The oblique impact on Gear's scheme: the field's state as Gear's velocity (docs/model.md §9.11).

The oblique field is first order, $dy/ds = f(y)$ on the law's clock $s$, with the state
$y = (x, v, u, w, F_s, W_{damping}, W_{slip}, W_{stick}, t)$ of `jaxdem.integrate._oblique_field`
(units: $\delta^*$, $V_n$, $m$). Gear's predictor–corrector (`jaxdem.integrate._gear`) integrates
$\ddot X = a(X, \dot X)$ for a vector $X$; with $\dot X = y$ and $a = f(\dot X)$ it integrates the
field, $X = \int y\,ds$ being a dummy position that nothing reads. Its corrector for
velocity-dependent forces then is, on $y$, the 5-value Gear corrector of a first-order equation
($c = 251/720, 1, 11/12, 1/3, 1/24$ on $y, \Delta s\,y', \dots$; Allen & Tildesley 1987, Table E.1:
$c_1/2$, $c_2$, $\tfrac32c_3$, ...), of local error $O(\Delta s^5)$.

`ObliqueSystem` is the `HybridSystem`: the phase is the mode (stick, slip, free), the memory
the `ObliqueEnd` of the chain (the context $(\text{mode}, \sigma, \text{turned}, \text{armed})$
and the bookkeeping of the turn, the re-stick, the capture and the end), the guards and the
jump are `_guards` and `_jump` themselves, so that Gear lands on each guard's own crossing
(`jaxdem.integrate._events`: per guard, on the step's polynomial) and restarts from the new
mode. The energies are components of $y$ (no integrands). The base step is a contact time over
`steps` (`step_size`; for JKR over its clock's rate at the turn too, `clock_rate_at_turn`),
graded towards $\delta = 0$ where the Tsuji term $\delta^{1/4}$ and the Mindlin stiffness
$\delta^{1/2}$ are singular (`singular_time`; the JKR field on its clock is polynomial in $u$:
no grading).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._runtime.traces import persistent_jit
from . import _oblique_field as field
from ._batch import gear_solve_batch
from ._columns import transposable
from ._oblique_field import ObliqueCoefficients, ObliqueEnd
from ._oblique_normal import HERTZ, JKR, potential
from ._scheme import GearOptions

Array = jax.Array

#: The contact time of the undamped Hertz impact in the units of the field ($\delta^*/V_n$):
#: $t_c = 2\int_0^1 d\xi/\sqrt{1 - \xi^{5/2}} = 2.9432$ (Johnson 1985, §11.4).
HERTZ_CONTACT_TIME = 2.9432
#: Gear steps per contact time of the oblique Gear solve, by default (`jaxdem.impact`'s count).
DEFAULT_STEPS_PER_CONTACT = 400
#: `ObliqueSystem.status` where an impact has ended (the contact ended, or captured).
ENDED = 1
#: Lanes per slot of the landing buffer (`gear_solve_batch`'s `landing_lanes`; its default is
#: 8): an oblique landing locates six guards and costs some 15 ordinary steps, and a lane
#: lands on 5-10 events, so a small buffer, full most iterations, is cheapest (bench_oblique:
#: 1.4 us per lane-step at 1/64 of the lanes, 2.4 us at 1/8, 1024 lanes; results identical).
LANES_PER_LANDING = 64


class ObliqueArgs(NamedTuple):
    """The traced data of one oblique Gear solve: the coefficients and the base step."""

    p: ObliqueCoefficients
    dt: Array  # contact time / steps per contact time (units of delta*/V_n)


def _ctx(phase, memory: ObliqueEnd) -> Array:
    """The context of `_rhs` and `_guards`: the memory's, with the mode the phase (a traced
    int32 or, in one lane's `lax.switch`, a Python int)."""
    return memory.ctx.at[0].set(jnp.asarray(phase, memory.ctx.dtype))


@dataclasses.dataclass(frozen=True)
class ObliqueSystem:
    """The oblique impact as a `HybridSystem` (module docstring): Gear's velocity is the state."""

    #: The normal law as a Python int (`HERTZ`, `DMT`, `JKR`): the other laws' formulas are
    #: folded away when the program is compiled; None: the traced `ObliqueCoefficients.law`.
    law: int | None = None
    n_guards: int = 6
    n_integrands: int = 0
    n_phases: int = 3
    guards_at_once: bool = True  # six guards, each a costly function (`jaxdem.integrate._events`)

    def coefficients(self, args: ObliqueArgs) -> ObliqueCoefficients:
        return args.p if self.law is None else args.p._replace(law=self.law)

    def acceleration(self, phase, x, v, memory: ObliqueEnd, args: ObliqueArgs) -> Array:
        return field._rhs(v, _ctx(phase, memory), self.coefficients(args))

    def guards(self, phase, x, v, memory: ObliqueEnd, args: ObliqueArgs) -> Array:
        return field._guards(v, _ctx(phase, memory), self.coefficients(args))

    def jump(self, phase, index, x, v, memory: ObliqueEnd, args: ObliqueArgs):
        """`_jump` at the landed state, the index by the chain's tie rule (`_tie`), one event
        more; the state goes on from the jumped one ($F_s$ set on a re-stick)."""
        p = self.coefficients(args)
        c = memory._replace(ctx=_ctx(phase, memory))
        index = field._tie(field._guards(v, c.ctx, p), v, index)
        nxt = field._jump(c, v[8], v, index, p)._replace(k=c.k + 1)
        return nxt.ctx[0].astype(jnp.int32), x, nxt.y, nxt

    def status(self, phase, x, v, memory: ObliqueEnd, args: ObliqueArgs) -> Array:
        return jnp.where(memory.done, ENDED, 0).astype(jnp.int32)

    def step_size(self, phase, x, v, memory: ObliqueEnd, args: ObliqueArgs) -> Array:
        return args.dt * jnp.ones_like(v[0])

    def singular_time(self, phase, x, v, memory: ObliqueEnd, args: ObliqueArgs) -> Array:
        r"""$\delta/|\dot\delta|$ in contact (Hertz, DMT: the field is singular at $\delta = 0$);
        inf for JKR, whose field on its clock is polynomial in $u$."""
        speed = jnp.abs(v[1])
        tau = v[0] / jnp.where(speed > 0, speed, 1.0)
        graded = (speed > 0) & (self.coefficients(args).law != JKR)
        return jnp.where(graded, jnp.maximum(tau, 0.0), jnp.inf)

    def integrands(self, phase, x, v, memory, args) -> Array:
        return jnp.zeros((0,), v.dtype)

    def antiderivatives(self, phase, tau, x, v, memory, args) -> Array:
        """None to integrate: the energies are components of the state."""
        return jnp.zeros((0,), v.dtype)

    def observe(self, phase, x, v, memory, args) -> Array:
        return v


def contact_time(p: ObliqueCoefficients) -> Array:
    r"""The time scale of the steps: the undamped Hertz contact time $2.9432\,\delta^*/V_n$ at
    the contact speed $(1 + 2W)^{1/2}$ ($W$: the depth of the DMT well, $\tfrac35f_a
    (\tfrac45f_a)^{2/3}$; the JKR one is bounded by $\phi\lambda$), $t_c \propto v^{-1/5}$."""
    f = jnp.maximum(p.adhesion, 0.0)
    # (as f^(5/3): the product f (0.8 f)^(2/3) has a NaN derivative at f = 0, 0 times inf)
    well = jnp.where(p.law == HERTZ, 0.0, 0.6 * 0.8 ** (2.0 / 3.0) * f ** (5.0 / 3.0))
    well = jnp.where(p.law == JKR, f * p.lam, well)
    return HERTZ_CONTACT_TIME * (1.0 + 2.0 * well) ** -0.1


def clock_rate_at_turn(p: ObliqueCoefficients) -> Array:
    r"""$q_m = (4u_m^3 - 1)/3$, JKR's clock rate $dt/ds$ at the turn; 1 for the other laws
    ($s = t$). Gear's step is fixed in $s$, so it is the contact time over the steps *and over*
    $q_m$: the real-time step at the turn, $q_m\Delta s$, is then Hertz's, and finer towards the
    ends, where $q \to 1$ (first contact) and 0 (the break). $u_m$ solves $\lambda(u^4 - u) =
    \delta_m$ (three fixed-point steps, $u \leftarrow (u + \delta_m/\lambda)^{1/4}$, a
    contraction for $u \ge 1$), $\delta_m = (1 + 2\phi\lambda)^{2/5}$ the undamped maximum
    overlap with the well's bound $\phi\lambda$ added to the kinetic energy (`contact_time`).
    Without it a fast, weakly adhesive impact ($\lambda \ll 1$: $u_m \approx \lambda^{-1/4}$,
    $q_m \approx \tfrac43\lambda^{-3/4}$, ~100 at 3 m/s and $w = 0.5$ J/m² on a 1 mm glass
    sphere) took a few steps in the middle of its contact and returned $e_t$ up to 0.4 off,
    marked converged; the finer step takes 2.4-4 times as many steps (docs/model.md §9.11)."""
    f = jnp.maximum(p.adhesion, 0.0)
    ratio = (1.0 + 2.0 * f * p.lam) ** 0.4 / jnp.where(p.law == JKR, p.lam, 1.0)
    u = (1.0 + ratio) ** 0.25
    for _ in range(3):
        u = (u + ratio) ** 0.25
    return jnp.where(p.law == JKR, jnp.maximum((4.0 * u**3 - 1.0) / 3.0, 1.0), 1.0)


def default_max_steps(steps: Array) -> Array:
    """The bound on Gear steps: `60 * steps + 4000` (as `jaxdem.impact`'s), an int32."""
    return (60 * steps + 4000).astype(jnp.int32)


def _solve_gear(
    p: ObliqueCoefficients,
    steps: Array,
    law: int | None = None,
    landing: int | None = None,
    gather: bool = True,
) -> tuple[ObliqueEnd, Array]:
    """A batch (1-D fields) of oblique impacts by `gear_solve_batch` at `steps` steps per
    contact time (a traced scalar: one program for every count): the ends and the Gear steps
    taken. `law`: the normal law, static (`ObliqueSystem.law`), or None (traced); `landing`:
    the landing buffer's lanes (default 1/`LANES_PER_LANDING` of the lanes).

    Differentiable in both modes: JAX's forward mode runs through Gear's `while_loop` but
    cannot be transposed, so the solve is `transposable` (`jaxdem.integrate._columns`: the
    Jacobian columns of the perturbed coefficients, one tangent loop, contracted lane by lane),
    which `jax.grad`, `jax.vjp` and `jax.jacrev` transpose."""

    def split(q: _GearInputs):
        end, n_steps = _solve_forward(ObliqueCoefficients(*q[:-1]), q[-1], law, landing, gather)
        floats, others = field.split_end(end)
        return floats, (*others, n_steps)

    floats, others = transposable(split)(_GearInputs(*p, steps))
    return field.join_end(floats, others[:-1]), others[-1]


#: The inputs of the transposable solve: the coefficients and the steps per contact time.
_GearInputs = NamedTuple(  # noqa: UP014 (the fields are ObliqueCoefficients')
    "_GearInputs", [*((f, Array) for f in ObliqueCoefficients._fields), ("steps", Array)]
)


def _solve_forward(p, steps, law, landing, gather) -> tuple[ObliqueEnd, Array]:
    """`_solve_gear`'s solve, forward-mode differentiable only (through Gear's loop)."""
    c0 = jax.vmap(field._start)(p)
    args = ObliqueArgs(p, contact_time(p) / steps / clock_rate_at_turn(p))
    options = GearOptions(max_steps=default_max_steps(steps))
    x0 = jnp.zeros_like(c0.y)
    phase0 = c0.ctx[:, 0].astype(jnp.int32)
    if landing is None:
        landing = max(1, p.u0.shape[0] // LANES_PER_LANDING)
    system = ObliqueSystem(law=law)
    sol = gear_solve_batch(
        system, x0, c0.y, phase0, c0, args, options, landing_lanes=landing, gather_landings=gather
    )
    end = sol.memory._replace(
        t=sol.v[:, 8],
        y=sol.v,
        ok=sol.status == ENDED,
        potential=jax.vmap(potential)(sol.v[:, 0], p),
    )
    return end, sol.n_steps


# Kept on disk once traced (`persistent_jit`, with `jaxdem.configure()`).
_solve_gear_jit = persistent_jit(_solve_gear, static_argnums=(2,), outputs=(ObliqueEnd,))


def solve_oblique_gear(
    p: ObliqueCoefficients,
    steps_per_contact=DEFAULT_STEPS_PER_CONTACT,
    *,
    law: int | None = None,
    with_steps: bool = False,
):
    """One impact (scalar fields) or a batch over the broadcast shape of the fields, by Gear
    at `steps_per_contact` steps per contact time: the same `ObliqueEnd` as
    `jaxdem.integrate.solve_oblique` (`ok`: the solve ended within its step budget). `law`: a
    Python int (`HERTZ`, `DMT`, `JKR`) that `p.law` holds in every lane compiles a program for
    that law alone (a fifth cheaper per step for Hertz, bench_oblique); None (default): one
    program for every law. With `with_steps`, `(end, n_steps)`, the Gear steps of each impact.
    A batch runs padded to its lane bucket (`in_lane_bucket`)."""
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in p))
    flat = ObliqueCoefficients(*(jnp.broadcast_to(x, shape).reshape(-1) for x in p))
    steps = jnp.asarray(steps_per_contact, flat.u0.dtype)
    end, n_steps = field.in_lane_bucket(_solve_gear_jit, flat, steps, law)
    end = jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), end)
    return (end, n_steps.reshape(shape)) if with_steps else end
