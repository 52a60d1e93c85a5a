r"""Reverse mode for a solve that only forward mode can differentiate: derivatives as Jacobian
columns of the perturbed inputs (issue 30's design, for one lane of scalar inputs, or for a batch
of independent lanes whose inputs are all of one shape, `(lanes,)`).

A solve whose phases chain in a `lax.while_loop` and whose phases have `custom_jvp` rules (the
oblique impact, `jaxdem.integrate._oblique`) has an exact tangent, but JAX cannot transpose it
(the tangent runs through the loop). `transposable(fn)` wraps `fn(p) -> (floats, others)` — `p`
a NamedTuple of scalar inputs, `floats` a pytree of float outputs, `others` a pytree of integer
or boolean outputs — in a `jax.custom_jvp` (symbolic zeros on) whose rule

1. finds the fields of `p` that carry a tangent ($k$ of them: a field computed without the
   differentiated quantities carries none);
2. computes, from the primals only, the $k$ Jacobian columns $J_{\cdot c} = \partial
   \mathrm{floats}/\partial p_c$: `fn`'s own forward-mode tangent along each basis vector, the
   $k$ directions as one `vmap` (the loop runs once, with $k$ tangents of its state);
3. returns $\sum_c J_{\cdot c}\,\dot p_c$, linear in the tangents.

For a batch (every field of `p` of shape `(lanes,)`, every output with a leading lane axis, no
lane depending on another's inputs), the basis vector of field $c$ is that field's tangent in
every lane at once, so column $c$ holds each lane's own derivative, and step 3 contracts lane by
lane.

So `jax.jvp` and `jax.jacfwd` cost one loop with $k$ tangents (for one perturbed field, what
the direct tangent costs), and JAX transposes step 3 for `jax.grad`, `jax.vjp`, `jax.jacrev`,
`vmap(grad)` at the same cost. The columns are themselves computed by a `transposable` function
one order up (columns of columns, by forward mode through the same rules), so a second
derivative in either mode — `jax.hessian`, `grad` of `grad` — is a loop with nested tangents.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero


def _float0(tree: Any) -> Any:
    return jax.tree.map(lambda x: np.zeros(np.shape(x), dtype=jax.dtypes.float0), tree)


def _columns(fn: Callable, fields: tuple[int, ...]) -> Callable:
    """`p -> ((floats, J), others)`: `fn`'s outputs and their derivatives along `fields`, one
    trailing axis of columns on every float output (forward mode, the columns vmapped)."""

    def columns(p):
        def along(e):
            tangent = [jnp.zeros_like(x) for x in p]
            for c, i in enumerate(fields):  # (a batch's field: the column of every lane at once)
                tangent[i] = jnp.broadcast_to(e[c].astype(tangent[i].dtype), jnp.shape(p[i]))
            return jax.jvp(lambda q: fn(q), (p,), (type(p)(*tangent),), has_aux=True)

        eye = jnp.eye(len(fields), dtype=jnp.result_type(*p))
        if len(fields) == 1:  # one column: the tangent itself, without a vmap of size 1
            floats, jac, others = along(eye[0])
            return (floats, jax.tree.map(lambda c: c[..., None], jac)), others
        floats, jac, others = jax.vmap(along, out_axes=(None, -1, None))(eye)
        return (floats, jac), others

    return columns


def transposable(fn: Callable) -> Callable:
    """`fn` with the derivative rule of the module docstring (any order, either mode)."""

    @jax.custom_jvp
    def solve(p):
        return fn(p)

    @functools.partial(solve.defjvp, symbolic_zeros=True)
    def _(primals, tangents):
        (p,), (tp,) = primals, tangents
        fields = tuple(i for i, t in enumerate(tp) if not isinstance(t, SymbolicZero))
        if not fields:
            floats, others = fn(p)
            return (floats, others), (jax.tree.map(jnp.zeros_like, floats), _float0(others))
        (floats, jac), others = transposable(_columns(fn, fields))(p)
        t = jnp.stack([jnp.asarray(tp[i]) for i in fields], axis=-1)  # (lanes..., k)

        def contract(c):  # c: (lanes..., output axes..., k)
            shape = t.shape[:-1] + (1,) * (c.ndim - t.ndim) + t.shape[-1:]
            return jnp.sum(c * t.reshape(shape).astype(c.dtype), axis=-1)

        return (floats, others), (jax.tree.map(contract, jac), _float0(others))

    return solve
