r"""A batched solve made composable: every `vmap` flattened into its lanes, every derivative by
forward sensitivities of the perturbed inputs only.

A *lane function* maps a pytree of inputs with a leading lane axis (one independent problem per
lane: an impact) and a scalar setting to a pytree of outputs with the same lane axis. jaxdem's
are the batched Gear loop (`jaxdem.integrate.gear_solve_batch`, screened, with its work queue)
and the reference solved lane after lane. `lane_function(raw)` wraps one so that:

- **`jax.vmap` reaches the batched loop.** Under `vmap` (nested too) the lanes of every mapped
  axis are flattened into one batch and `raw` runs once on all of them
  (`jax.custom_batching.custom_vmap`); `vmap` of the loop itself would run every branch of its
  `lax.cond`s and switches for every lane and every lane to the slowest.
- **Derivatives cost forward sensitivities, for what is differentiated.** The derivative rule
  (`jax.custom_jvp`, symbolic zeros on) sees which inputs carry a tangent (an input computed
  without the differentiated parameters carries none) and computes, from the primals only, the
  Jacobian columns of those inputs: `raw` differentiated in forward mode along each, all columns
  in one batched loop beside the primal one ($k$ perturbed scalars per lane: $k$ tangents of
  the loop state). The rule returns the columns contracted with the tangents, linear in them,
  so JAX transposes it for reverse mode: `jax.jvp`, `jax.jacfwd`, `jax.grad`, `jax.jacrev`,
  `vmap(grad)` work, at the cost of one loop with $k$ tangents whatever the mode. The columns
  are themselves a lane function of the same kind, one order up, so a second derivative
  (`jax.hessian`, `grad` of `grad`) takes the mixed columns of both orders from one loop with
  nested tangents, and so on.

At order $n$ the function returns every mixed partial derivative of the float outputs along the
column sets of its $n$ levels (`Levels`): keyed by the subset of levels differentiated along,
each with one trailing axis of columns per level in the subset. Integer and boolean outputs (a
status, a phase, a step count) are carried beside them and have no derivative.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import custom_batching
from jax.custom_derivatives import SymbolicZero

Array = jax.Array

#: For each level of differentiation, the indices (into the flattened inputs) of the inputs
#: that carry a tangent there.
Levels = tuple[tuple[int, ...], ...]


def _is_float(x: Any) -> bool:
    return jnp.issubdtype(jnp.result_type(x), jnp.inexact)


def _lane_size(x: Array) -> int:
    """Scalars per lane of an input leaf (its size over the lane axis)."""
    return int(np.prod(np.shape(x)[1:], dtype=int))


@functools.cache
def lane_function(raw: Callable[[Any, Array], tuple[Any, Any]]) -> Callable[[Any, Array], Any]:
    """`raw(inputs, setting) -> (floats, others)` (module docstring), composable with `vmap` and
    every derivative: `floats` a pytree of float arrays, `others` one of integer and boolean
    arrays (no derivative), each with the lane axis first.

    `raw` must be hashable (one wrapped function per distinct `raw`, e.g. a frozen dataclass or
    a module-level function): its compiled loops are shared by every call. `setting` is a
    scalar shared by all lanes (jaxdem's: the steps per contact time); it is not
    differentiated, and a `vmap` over it runs the batch once per value (`lax.map`)."""

    def call(inputs: Any, setting: Array) -> tuple[Any, Any]:
        floats, others = _level(raw, ())(inputs, setting)
        return floats[()], others

    return call


def _nested(raw: Callable, levels: Levels, inputs: Any, setting: Array):
    """`raw` with forward-mode columns at every level: `({subset: floats}, others)`.

    The innermost call is `raw` itself; each level is `jax.jvp` along a basis of its perturbed
    inputs (one column per scalar per lane), the columns batched by `vmap` (appended as the
    last axis of every tangent), the primal computed once."""
    if not levels:
        floats, others = raw(inputs, setting)
        return {(): floats}, others
    *inner, columns = levels
    depth = len(inner)
    flat, tree = jax.tree.flatten(inputs)
    sizes = [_lane_size(flat[i]) for i in columns]
    total = sum(sizes)

    def of(*perturbed):
        leaves = list(flat)
        for i, x in zip(columns, perturbed, strict=True):
            leaves[i] = x
        return _nested(raw, tuple(inner), jax.tree.unflatten(tree, leaves), setting)

    def push(basis):
        return jax.jvp(of, [flat[i] for i in columns], basis, has_aux=True)

    # The basis: column c is one scalar of one perturbed input, 1 in every lane.
    eye = np.eye(total)
    offsets = np.cumsum([0] + sizes)
    basis = [
        jnp.broadcast_to(
            eye[:, offsets[j] : offsets[j + 1]]
            .reshape((total, 1) + np.shape(flat[i])[1:])
            .astype(jnp.result_type(flat[i])),
            (total,) + np.shape(flat[i]),
        )
        for j, i in enumerate(columns)
    ]
    primal, tangent, others = jax.vmap(push, out_axes=(None, -1, None))(basis)
    out = dict(primal)
    for key, value in tangent.items():
        out[key + (depth,)] = value
    return out, others


def _flatten_lanes(axis_size: int, in_batched: Any, inputs: Any) -> Any:
    """Every input as lanes of the whole batch: a mapped axis (leading) merged with the lane
    axis behind it, an unmapped input broadcast over it first."""

    def merge(x, batched):
        if not batched:
            x = jnp.broadcast_to(x, (axis_size,) + jnp.shape(x))
        return x.reshape((-1,) + x.shape[2:])

    return jax.tree.map(merge, inputs, in_batched)


@functools.cache
def _batched(raw: Callable, levels: Levels) -> Callable:
    """`_nested(raw, levels)` as a `custom_vmap`: under `vmap` the mapped axis is merged into
    the lanes (`_flatten_lanes`) and the function runs once on the whole batch."""

    @custom_batching.custom_vmap
    def batched(inputs, setting):
        return _nested(raw, levels, inputs, setting)

    @batched.def_vmap
    def _(axis_size, in_batched, inputs, setting):
        inputs_batched, setting_batched = in_batched
        if setting_batched:  # a setting per batch element: one batched call per value
            out = _map_setting(batched, axis_size, inputs_batched, inputs, setting)
        else:
            leaf, mapped = jax.tree.leaves(inputs)[0], jax.tree.leaves(inputs_batched)[0]
            n = leaf.shape[1] if mapped else leaf.shape[0]
            out = batched(_flatten_lanes(axis_size, inputs_batched, inputs), setting)
            out = jax.tree.map(lambda o: o.reshape((axis_size, n) + o.shape[1:]), out)
        return out, jax.tree.map(lambda _: True, out)

    return batched


@functools.cache
def _level(raw: Callable, levels: Levels) -> Callable:
    """The lane function of order `len(levels)`: `custom_jvp` (module docstring) around
    `custom_vmap` (lanes flattened) around `_nested`."""

    batched = _batched(raw, levels)

    @jax.custom_jvp
    def solve(inputs, setting):
        return batched(inputs, setting)

    @functools.partial(solve.defjvp, symbolic_zeros=True)
    def _(primals, tangents):
        inputs, setting = primals
        if not isinstance(tangents[1], SymbolicZero):
            raise ValueError(
                "the setting of a lane function (jaxdem: steps_per_contact) is a numerical "
                "setting and has no derivative; differentiate with respect to the physical "
                "inputs, and compare step counts by calling at each (e.g. a convergence study)"
            )
        flat_t = jax.tree.leaves(tangents[0], is_leaf=lambda t: isinstance(t, SymbolicZero))
        columns = tuple(
            i for i, t in enumerate(flat_t) if not isinstance(t, SymbolicZero) and _is_float(t)
        )
        if not columns:  # nothing perturbed (e.g. only the setting)
            floats, others = batched(inputs, setting)
            return (floats, others), (jax.tree.map(jnp.zeros_like, floats), _float0(others))
        order = len(levels)
        up, others = _level(raw, levels + (columns,))(inputs, jax.lax.stop_gradient(setting))
        # The tangents of the perturbed inputs, per lane: (lanes, columns).
        t_cols = jnp.concatenate([flat_t[i].reshape(flat_t[i].shape[0], -1) for i in columns], 1)
        primal = {k: v for k, v in up.items() if order not in k}
        tangent = {
            k: jax.tree.map(lambda c: _contract(c, t_cols), up[k + (order,)]) for k in primal
        }
        return (primal, others), (tangent, _float0(others))

    return solve


def _map_setting(batched, axis_size, inputs_batched, inputs, setting):
    """A batch whose setting is mapped too: one batched call per value (in turn)."""

    def one(i):
        lanes = jax.tree.map(lambda x, b: x[i] if b else x, inputs, inputs_batched)
        return batched(lanes, setting[i])

    return jax.lax.map(one, jnp.arange(axis_size))


def _contract(columns: Array, t: Array) -> Array:
    r"""$\sum_c J_{\ldots c}\,t_c$ per lane: `columns` (lanes, ..., C), `t` (lanes, C)."""
    t = t.reshape((t.shape[0],) + (1,) * (columns.ndim - 2) + (t.shape[1],))
    return jnp.sum(columns * t.astype(columns.dtype), axis=-1)


def _float0(others: Any) -> Any:
    return jax.tree.map(lambda x: np.zeros(np.shape(x), dtype=jax.dtypes.float0), others)
