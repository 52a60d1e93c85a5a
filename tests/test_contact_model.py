r"""The contact-model interface: a trivial law plugged in through every path.

A linear spring–dashpot, $m\ddot x = -(kx + c\dot x)$ while the surfaces touch ($x > 0$), is a
`jaxdem.ContactModel` of 40 lines (below). Registered as `"spring-dashpot"`, it runs unchanged
through Gear and the diffrax reference (`jaxdem.impact`), sweeps, the critical sticking
velocity, calibration and the command line, and each path must reproduce its exact solution:
with $\omega = (k/m)^{1/2}$, $\zeta = c/(2\sqrt{mk})$ and $\omega_d = \omega\sqrt{1-\zeta^2}$,

- restitution $e = \exp(-\pi\zeta/\sqrt{1-\zeta^2})$ and contact time $\pi/\omega_d$;
- largest overlap $x_{max} = (v_0/\omega)\exp(-\zeta\varphi/\sqrt{1-\zeta^2})$ with
  $\varphi = \arccos\zeta$ (reached at $\omega_d t = \varphi$).

Here $k = E^{eff}R^{eff}$, $m = m^{eff}$ and $c = \alpha_d\sqrt{mk}/2$ ($\zeta = \alpha_d/4$).
"""

from __future__ import annotations

import dataclasses
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxdem
from jaxdem.cli._main import main
from jaxdem.integrate import Scales

LOADING, UNLOADING, APART = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class SpringDashpot(jaxdem.ContactModel):
    """Linear spring–dashpot; the state is the overlap, the memory the largest overlap."""

    n_guards = 1

    @property
    def name(self) -> str:
        return "spring-dashpot"

    def coefficients(self, params):
        k = jaxdem.effective_modulus(params) * params.r_eff
        m = jaxdem.effective_mass(params)
        length = jnp.asarray(params.separation)
        time = jnp.sqrt(m / k)
        return {"damping": 0.5 * jnp.asarray(params.alpha_d)}, Scales(length, k * length, time, m)

    def start(self, coeffs):
        return LOADING, jnp.zeros(()), jnp.zeros(())

    def contact_time(self, coeffs, v):
        return math.pi * jnp.ones_like(v)

    def mass(self, coeffs):
        return 1.0

    def forces(self, phase, x, v, memory, coeffs):
        touching = phase != APART
        return jnp.where(touching, x, 0.0), jnp.where(touching, coeffs["damping"] * v, 0.0)

    def guards(self, phase, x, v, memory, coeffs):
        # Loading ends at the turning point, unloading where the overlap returns to zero.
        return jnp.stack([jnp.select([phase == LOADING, phase == UNLOADING], [v, x], 1.0)])

    def jump(self, phase, index, x, v, memory, coeffs):
        turned = phase == LOADING
        new_phase = jnp.where(turned, UNLOADING, APART).astype(jnp.int32)
        return new_phase, x, jnp.where(turned, 0.0, v), jnp.where(turned, x, memory)

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return phase != APART

    def escape_energy(self, phase, x, v, memory, coeffs):
        return 0.5 * v**2 + 0.5 * x**2  # no attraction: never stuck

    def curve_potential(self, phase, x, memory, coeffs):
        return jnp.where(phase != APART, 0.5 * x**2, 0.0)

    def extent(self, phase, x, v, memory, coeffs, stuck):
        return jnp.maximum(memory, x)


jaxdem.register_model("spring-dashpot", SpringDashpot)

ALPHAS = np.array([0.1, 0.5, 1.0, 2.0])
V0 = 0.5


def exact(params, alpha, v0):
    """Restitution, contact time (s) and largest overlap (m) of the linear spring–dashpot."""
    k = float(jaxdem.effective_modulus(params)) * float(params.r_eff)
    m = float(jaxdem.effective_mass(params))
    zeta = np.asarray(alpha) / 4
    omega = math.sqrt(k / m)
    root = np.sqrt(1 - zeta**2)
    e = np.exp(-math.pi * zeta / root)
    x_max = v0 / omega * np.exp(-zeta * np.arccos(zeta) / root)
    return e, math.pi / (omega * root), x_max


@pytest.fixture(scope="module")
def params():
    return jaxdem.limestone(adhesion_force=0.0)


@pytest.mark.parametrize("solver", ["gear", "diffrax"])
def test_impact_reproduces_the_exact_solution(params, solver):
    out = jaxdem.impact(params._replace(alpha_d=ALPHAS), V0, "spring-dashpot", solver=solver)
    e, t_c, x_max = exact(params, ALPHAS, V0)
    assert np.all(np.asarray(out.status) == jaxdem.DETACHED)
    np.testing.assert_allclose(out.restitution, e, rtol=1e-8)
    np.testing.assert_allclose(out.contact_time, t_c, rtol=1e-6)
    np.testing.assert_allclose(out.max_overlap, x_max, rtol=1e-8)
    m = float(jaxdem.effective_mass(params))
    lost = out.energy_damping + out.energy_plastic
    np.testing.assert_allclose(lost, 0.5 * m * V0**2 * (1 - e**2), rtol=1e-6)
    assert np.all(np.asarray(out.valid)) and not np.any(np.asarray(out.yielded))


def test_sweep_vcs_and_calibration_paths(params):
    v0 = np.array([0.1, 1.0, 3.0])
    table = jaxdem.sweep(params._replace(alpha_d=ALPHAS[None, :]), v0[:, None], "spring-dashpot")
    e, _, _ = exact(params, table["alpha_d"], table["v0"])
    np.testing.assert_allclose(table["restitution"], e, rtol=1e-8)
    assert table.meta["model"] == "spring-dashpot"
    # Nothing attracts, so nothing sticks: every lane is detached over the whole range.
    vcs = jaxdem.critical_sticking_velocity(
        params._replace(alpha_d=ALPHAS), "spring-dashpot", v_min=1e-3, v_max=10.0
    )
    assert np.all(np.asarray(vcs.status) == jaxdem.VcsStatus.BELOW_RANGE)
    assert np.all(np.isnan(vcs.v_cs))
    # Calibration inverts e(alpha_d) = exp(-pi z / sqrt(1 - z^2)), z = alpha_d / 4.
    targets = np.array([0.3, 0.6, 0.9])
    fit = jaxdem.calibrate_damping(targets, params, V0, "spring-dashpot")
    zeta = -np.log(targets) / np.sqrt(np.pi**2 + np.log(targets) ** 2)
    assert np.all(np.asarray(fit.converged))
    np.testing.assert_allclose(fit.alpha_d, 4 * zeta, rtol=1e-6)


def test_command_line_takes_the_registered_model(capsys, params):
    code = main(["impact", "--model", "spring-dashpot", "--v0", "0.5", "--alpha-d", "1", "--json"])
    out, err = capsys.readouterr()
    result = json.loads(out)
    e, _, _ = exact(params, 1.0, 0.5)
    assert code == 0 and result["model"] == "spring-dashpot" and "yield_law" not in result
    assert result["restitution"] == pytest.approx(float(e), rel=1e-8)
    # Tomas' options do not apply to it: refused with one line naming the flag.
    code = main(["impact", "--model", "spring-dashpot", "--v0", "1", "--yield-law", "printed"])
    err = capsys.readouterr().err
    assert code == 2 and "yield_law" in err and len(err.strip().splitlines()) == 1


#: One impact per built-in law that detaches (after yielding, where the law yields), so that
#: every parameter the law reads moves its outcome.
READS_CASES = {
    "elastic": ("limestone", 1.0),
    "elastic-plastic": ("limestone", 1.0),
    "jkr": ("limestone", 1.0),
    "dmt": ("limestone", 1.0),
    "thornton-ning": ("ammonium-fluorescein-silicon", 3.0),
}


def _moved(params, name):
    """`params` with the field `name` moved to another valid value (down by 10 %, keeping
    Thornton-Ning's surface energy below its bound; a zero to a small non-zero value)."""
    x = float(getattr(params, name))
    small = {"alpha_d": 0.1, "adhesion_force": -1e-9, "surface_energy": 0.01}
    small["kappa_p"] = 0.1 * float(params.kappa_a)
    return params._replace(**{name: 0.9 * x if x != 0 else small[name]})


@pytest.mark.parametrize("name", READS_CASES)
def test_a_law_reads_exactly_the_parameters_it_declares(name):
    """`ContactModel.reads` is the truth: moving a field outside it changes no outcome (to
    rounding), moving one inside it changes the outcome of a detaching impact. The command line
    refuses the flags of the fields outside it (`tests/test_cli_safety.py`)."""
    material, v0 = READS_CASES[name]
    base = jaxdem.load_material(material)
    fields = jaxdem.Params._fields
    batch = [base] + [_moved(base, f) for f in fields]
    params = jaxdem.Params(*(np.array([float(getattr(p, f)) for p in batch]) for f in fields))
    out = jaxdem.impact(params, np.full(len(batch), v0), name)  # one 16-lane program
    assert np.all(np.asarray(out.status) == jaxdem.DETACHED)
    q = np.stack(
        [
            np.asarray(getattr(out, k))
            for k in ("restitution", "max_overlap", "contact_time", "energy_damping")
        ]
    )
    change = np.max(np.abs(q[:, 1:] - q[:, :1]) / np.abs(q[:, :1]), axis=0)
    reads = jaxdem.ContactModel.named(name).reads()
    for field, moved in zip(fields, change, strict=True):
        assert (moved > 1e-6) if field in reads else (moved < 1e-12), (field, moved)
