r"""The Chung & Ooi (2011) suite run by jaxdem: each test's impacts, batched, beside the closed
forms of `jaxdem.paper._chung_ooi`, as the rows of the report's tables and the lines of its
figures (an edge module; `jaxdem.paper._chung_ooi_report` writes them).

Every impact goes through `jaxdem.studies.oblique_impact_components` in batches of `LANES`
lanes (padded by repeating the last case), so the whole suite runs one compiled program. Each
table row compares one quantity with its closed form and gives a verdict:

- `agrees`: the difference is within the row's tolerance (relative, or absolute where the
  closed form is 0);
- `differs (a)`: below the rigid-body gross-sliding threshold, where a compliant contact is
  not the rigid body (tests 4–6; `REASONS["a"]`);
- `differs (b)`: gross sliding of a spinning sphere (tests 6 and 8), beyond the rigid-body friction impulse by the tensile
  tail of the unclipped normal force, within its bound (`REASONS["b"]`);
- `DIFFERS (unexplained)`, or `NOT CONVERGED`: anything else — a failure, never expected.

Test 8 runs its two spheres through `jaxdem.studies.oblique_impact_pair` in the same lanes
(`in_lanes`). SI units; angles in degrees.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import numpy as np

from ..studies import oblique_impact_components
from . import _chung_ooi as co

#: Lanes of the one compiled program every batch runs through.
LANES = 16
#: Tolerances (relative): the normal tests, whose solve runs at rtol = atol = 1e-10 a step;
#: the gross-sliding limits of tests 4–5, which also hold the compliance effects (the brief
#: stick at first contact, the elastic lag of the force behind the cap; docs/model.md §9.6).
TOL_NORMAL, TOL_SLIDING = 1e-6, 2e-4
#: The angular momentum about the contact point, $m(V_t + jR\omega)$: the tangential force acts
#: there, so it is conserved (in every regime, rigid or compliant); Runge–Kutta keeps linear
#: invariants to rounding.
TOL_MOMENTUM = 1e-9
#: Test 7, where no tangential force acts: exact to rounding. The diffrax chain returns the
#: spin and the tangential velocity bit for bit; Gear's Nordsieck vector holds the state scaled
#: by the step ($\Delta s\,y$, rescaled at every change of step), so its state carries
#: rounding of a few units in the last place (measured: 4, relative 8.9e-16).
TOL_ROUNDING = 1e-13
#: Test 6: the friction impulse beyond the rigid body's that the tensile tail explains
#: (3.3 % at e = 0.5 in full sliding, docs/model.md §9.2).
TENSILE_EXCESS_BOUND = 0.04

SLIDING = "the rigid-body gross-sliding threshold"

REASONS = {
    "a": "below the gross-sliding threshold, |V_c| < (1 + 1/j)·μ(1+e)·V_n (tan θ < 3.5μ(1+e) "
    "without spin): the rigid-body answer (the sphere leaves rolling, V'_c = 0) assumes an "
    "infinitely stiff tangential contact. jaxdem's has the finite Mindlin compliance "
    "k_t = 8G*a: it sticks, micro-slips and returns stored tangential elastic energy, so the "
    "contact point leaves with V'_c ≠ 0, often reversed (Maw, Barber & Fawcett 1976; measured "
    "by Kharaz, Gorham & Salman 2001). No closed form holds there: it is the suite's "
    "code-to-code comparison (docs/model.md §9.6).",
    "b": "the normal force (Hertz + Tsuji) is not clipped: with damping it turns tensile just "
    "before separation, where the Coulomb cap μF_n is 0, so the friction impulse "
    "μ∫F_n⁺dt exceeds the rigid-body μm(1+e)V_n by the tensile impulse (3.3 % at e = 0.5 in "
    "full sliding; less near the threshold, where the contact first sticks). Accepted when "
    f"the excess lies in (0, {TENSILE_EXCESS_BOUND:.0%}] (docs/model.md §9.2).",
}


class Settings(NamedTuple):
    """The grids: `speed_factors` (tests 1–2, times the test's speed), `restitutions` (test 3),
    `angles` (tests 4 and 6, deg), `tangential` (test 5, m/s), `spins` (test 7, rad/s); each a
    pair (curve, table): the figure's points and the table's (a subset); `solver`, the oblique
    solve's (`oblique_impact`'s: "diffrax", or "gear" at its default steps per contact time)."""

    speed_factors: tuple
    restitutions: tuple
    angles: tuple
    tangential: tuple
    spins: tuple
    solver: str = "diffrax"


_T5 = (0.1, 0.5, 1.0, 2.0, 5.0, 8.0, 10.0, 11.0, 15.0, 20.0, 30.0, 50.0, 70.0)
_T7 = (0.175, 0.5, 1.0, 2.0, 5.0, 10.0, 21.0)
FULL = Settings(
    speed_factors=(tuple(np.geomspace(0.1, 10.0, 9)), (1.0,)),
    restitutions=(tuple(np.round(np.linspace(0.1, 1.0, 10), 12)), co.TESTS[3]["restitution"]),
    angles=(tuple(float(a) for a in range(1, 90)), tuple(float(a) for a in range(5, 90, 5))),
    tangential=(tuple(sorted({*np.geomspace(0.1, 70.0, 40), *_T5})), _T5),
    spins=(tuple(sorted({*np.geomspace(0.175, 21.0, 20), *_T7})), _T7),
)
SMOKE = Settings(
    speed_factors=((0.5, 1.0, 2.0), (1.0,)),
    restitutions=(co.TESTS[3]["restitution"], co.TESTS[3]["restitution"]),
    angles=((10.0, 30.0, 45.0, 80.0), (10.0, 30.0, 45.0, 80.0)),
    tangential=((2.0, 20.0, 70.0), (2.0, 20.0, 70.0)),
    spins=((0.5, 5.0), (0.5, 5.0)),
)


class Row(NamedTuple):
    """One line of a test's table: the `quantity` of `material` at abscissa `x`, jaxdem's
    value, the closed form's, their `difference` (relative, or absolute where the closed form
    is 0: `relative` False), the `tolerance` and the `verdict`."""

    material: str
    x: float
    quantity: str
    jaxdem: float
    closed_form: float
    difference: float
    relative: bool
    tolerance: float
    verdict: str


class Line(NamedTuple):
    """A line of a figure: `kind` "jaxdem" (markers), "closed" (the closed form, broad and
    pale) or "beside" (another jaxdem curve it is compared with, crosses)."""

    x: Any
    y: Any
    label: str
    kind: str
    material: str


class Panel(NamedTuple):
    """One axes of a test's figure; `vlines`: abscissae marked (dotted), `vlabel` what they
    are (the rigid-body sliding threshold, the test's speed)."""

    ylabel: str
    lines: list
    logx: bool = False
    logy: bool = False
    vlines: tuple = ()
    vlabel: str = ""


class BenchmarkRun(NamedTuple):
    """A test's results: its `rows`, its figure (`panels` over `xlabel`), the abscissa's name
    in the table (`x_name`), the set-up in words, the impacts run."""

    number: int
    title: str
    setup: str
    x_name: str
    xlabel: str
    panels: list
    rows: list
    n_impacts: int


# ----------------------------------------------------------------------------------------------
# Batches.

_COLUMNS = (
    "normal_velocity",
    "tangential_velocity",
    "friction",
    "restitution",
    "omega0",
    "radius",
    "density",
    "youngs_modulus",
    "poisson_ratio",
    "target_youngs_modulus",
    "target_poisson_ratio",
)


def in_lanes(fn: Any, cols: dict[str, np.ndarray]) -> Any:
    """`fn(chunk)` for every `LANES`-lane chunk of the columns `cols` (1-D, one length; the
    last chunk padded by repeating its last case), so that every call runs the one compiled
    program; the outcomes (NamedTuples of arrays, nested or not) joined as numpy arrays."""
    n = len(next(iter(cols.values())))
    parts = []
    for start in range(0, n, LANES):
        chunk = {}
        for k, v in cols.items():
            x = v[start : start + LANES]
            chunk[k] = np.concatenate([x, np.full(LANES - len(x), x[-1])])
        parts.append(fn(chunk))
    return jax.tree.map(lambda *a: np.concatenate([np.asarray(x) for x in a])[:n], *parts)


def _components(chunk: dict, solver: str) -> Any:
    vn, vt, mu = (chunk.pop(k) for k in ("normal_velocity", "tangential_velocity", "friction"))
    return oblique_impact_components(vn, vt, mu, solver=solver, **chunk)


def solve(*, solver: str, **cases: Any) -> Any:
    """Every case (the `_COLUMNS` as arrays or scalars, broadcast) through the `LANES`-lane
    program of `solver`; an `ObliqueOutcome` of numpy arrays."""
    missing = set(_COLUMNS) - set(cases)
    if missing:
        raise ValueError(f"solve: missing {sorted(missing)}")
    n = max(np.size(v) for v in cases.values())
    cols = {k: np.broadcast_to(np.asarray(v, float), (n,)) for k, v in cases.items()}
    return in_lanes(functools.partial(_components, solver=solver), cols)


def _material(name: str, n: int, **extra: Any) -> dict:
    m = co.material(name)
    return {
        "youngs_modulus": np.full(n, m["youngs_modulus"]),
        "poisson_ratio": np.full(n, m["poisson_ratio"]),
        "density": np.full(n, m["density"]),
        "target_youngs_modulus": np.full(n, math.inf),
        "target_poisson_ratio": np.full(n, m["poisson_ratio"]),
        **extra,
    }


def _verdict(j: float, c: float, tol: float, explained: str | None, converged: bool) -> Row:
    relative = c != 0
    d = abs(j - c) / abs(c) if relative else abs(j - c)
    if not converged:
        verdict = "NOT CONVERGED"
    elif d <= tol:
        verdict = "agrees"
    elif explained:
        verdict = f"differs ({explained})"
    else:
        verdict = "DIFFERS (unexplained)"
    return Row("", math.nan, "", float(j), float(c), float(d), relative, tol, verdict)


def row(material, x, quantity, j, c, tol, explained=None, converged=True) -> Row:
    """The table row comparing jaxdem's `j` with the closed form `c` (`_verdict`)."""
    r = _verdict(j, c, tol, explained, bool(converged))
    return r._replace(material=material, x=float(x), quantity=quantity)


def _table_mask(curve: Any, table: Any) -> np.ndarray:
    return np.isclose(np.asarray(curve)[:, None], np.asarray(table)[None, :]).any(axis=1)


def _dense(values: Any, n: int = 400, log: bool = False) -> np.ndarray:
    lo, hi = min(values), max(values)
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


def _add(
    panels,
    rows,
    name,
    x,
    mask,
    quantities,
    explained,
    converged,
    fine_x,
    fine,
    closed_label="rigid body",
):
    """Append `name`'s lines and table rows: `quantities` are (label, jaxdem, closed form,
    tolerance) over the points `x` (rows where `mask`), the first `len(panels)` also drawn,
    with `fine` their closed forms over `fine_x`; a quantity past them is in the table only
    (the angular momentum: no difference there is explained, it must agree)."""
    for panel, (_, got, _, _), dense in zip(panels, quantities, fine, strict=False):
        panel.lines.append(Line(x, got, f"jaxdem, {name}", "jaxdem", name))
        panel.lines.append(Line(fine_x, dense, f"{closed_label}, {name}", "closed", name))
    for k, (label, got, closed, tol) in enumerate(quantities):
        why = explained if k < len(panels) else np.full(len(x), None)
        for i in np.flatnonzero(mask):
            rows.append(row(name, x[i], label, got[i], closed[i], tol, why[i], converged[i]))


def spin_verdicts(tangential_velocity: Any, rigid_tangential_velocity: Any, sliding: Any) -> Any:
    """The explanations of a spin test's rows (V_t = 0 before: tests 6 and 8): "a" below the
    rigid body's gross-sliding threshold (not `sliding`); in gross sliding "b" where the
    friction impulse, jaxdem's `tangential_velocity` $V'_t$ over the rigid body's, exceeds the
    rigid body's by (0, `TENSILE_EXCESS_BOUND`], else None (it must agree)."""
    excess = np.asarray(tangential_velocity) / np.asarray(rigid_tangential_velocity) - 1.0
    tail = (excess > 0) & (excess <= TENSILE_EXCESS_BOUND)
    return np.where(np.asarray(sliding), np.where(tail, "b", None), "a")


# ----------------------------------------------------------------------------------------------
# Tests 1-3: the normal impact.


def _hertz_test(number: int, s: Settings) -> BenchmarkRun:
    """Tests 1 (two identical spheres, as one sphere on a wall of the same material:
    `pair_as_wall`) and 2 (a sphere on a rigid plane): δ_max, F_max and t_c against Hertz."""
    spec = co.TESTS[number]
    pair = number == 1
    v0 = (2.0 if pair else 1.0) * spec["speed"]  # test 1: +-10 m/s, 20 m/s relative
    factors, table = (np.asarray(x) for x in s.speed_factors)
    speeds = v0 * factors
    n = len(speeds)
    quantities = (
        ("δ_max (m)", "max_overlap", co.hertz_max_overlap),
        ("F_max (N)", "max_elastic_force", co.hertz_max_force),
        ("t_c (s)", "contact_time", co.hertz_contact_time),
    )
    panels = [
        Panel(q[0], [], logx=True, logy=True, vlines=(v0,), vlabel="the test's speed")
        for q in quantities
    ]
    rows, total = [], 0
    for name in spec["materials"]:
        m = co.material(name)
        big_r, nu, e = spec["radius"], m["poisson_ratio"], m["youngs_modulus"]
        mass = 4.0 / 3.0 * math.pi * m["density"] * big_r**3
        if pair:  # reduced mass and radius of the pair; both spheres' compliances
            r, rho = co.pair_as_wall(big_r, m["density"])
            cols = _material(
                name, n, radius=r, density=np.full(n, rho), target_youngs_modulus=np.full(n, e)
            )
            args = (mass / 2.0, big_r / 2.0, e / (2.0 * (1.0 - nu**2)))
        else:
            cols = _material(name, n, radius=big_r)
            args = (mass, big_r, e / (1.0 - nu**2))
        out = solve(
            solver=s.solver,
            normal_velocity=speeds,
            tangential_velocity=0.0,
            friction=0.0,
            restitution=1.0,
            omega0=0.0,
            **cols,
        )
        total += n
        fine = _dense(speeds, log=True)
        for panel, (label, field, closed) in zip(panels, quantities, strict=True):
            got = np.asarray(getattr(out, field))
            panel.lines.append(Line(speeds, got, f"jaxdem, {name}", "jaxdem", name))
            panel.lines.append(
                Line(fine, np.asarray(closed(*args, fine)), f"Hertz, {name}", "closed", name)
            )
            for i in np.flatnonzero(_table_mask(factors, table)):
                c = float(closed(*args, speeds[i]))
                rows.append(
                    row(name, speeds[i], label, got[i], c, TOL_NORMAL, converged=out.converged[i])
                )
    what = "two identical spheres head-on" if pair else "a sphere on a rigid plane"
    setup = (
        f"{what}, R = {spec['radius']:g} m, "
        + (f"±{spec['speed']:g} m/s ({v0:g} m/s relative)" if pair else f"{v0:g} m/s normal")
        + ", elastic (e = 1); "
        + (
            "the pair runs as one sphere of radius R/2 and density 4ρ on a wall with the "
            "second sphere's elastic constants (`pair_as_wall`: the same reduced mass and "
            "radius, hence the same relative normal motion)"
            if pair
            else ""
        )
    )
    title = "Elastic normal impact of " + what
    return BenchmarkRun(
        number, title, setup.rstrip("; "), "v (m/s)", "impact speed v (m/s)", panels, rows, total
    )


def _restitution_test(s: Settings) -> BenchmarkRun:
    """Test 3: the restitution set (Tsuji's α_d by the exact inverse) is what comes out."""
    spec = co.TESTS[3]
    curve, table = (np.asarray(x, float) for x in s.restitutions)
    n = len(curve)
    panel = Panel("e (jaxdem)", [Line(np.r_[0.0, 1.0], np.r_[0.0, 1.0], "e = e_set", "closed", "")])
    rows = []
    for name in spec["materials"]:
        out = solve(
            solver=s.solver,
            normal_velocity=spec["speed"],
            tangential_velocity=0.0,
            friction=0.0,
            restitution=curve,
            omega0=0.0,
            **_material(name, n, radius=spec["radius"]),
        )
        got = np.asarray(out.normal_restitution)
        panel.lines.append(Line(curve, got, f"jaxdem, {name}", "jaxdem", name))
        for i in np.flatnonzero(_table_mask(curve, table)):
            rows.append(
                row(name, curve[i], "e", got[i], curve[i], TOL_NORMAL, converged=out.converged[i])
            )
    setup = (
        f"a sphere on a rigid plane, R = {spec['radius']:g} m, {spec['speed']:g} m/s, "
        "Tsuji's damping α_d from the set e by the exact inverse for Hertz–Tsuji "
        "(`damping_from_restitution`, Antypov & Elliott 2011)"
    )
    return BenchmarkRun(
        3,
        "Normal impact with a set coefficient of restitution",
        setup,
        "e_set",
        "set restitution e_set",
        [panel],
        rows,
        n * len(spec["materials"]),
    )
