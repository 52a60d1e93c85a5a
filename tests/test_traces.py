"""Trace once per machine (`jaxdem._runtime.traces`): a kernel's traced program is kept on disk
(once configured) and read back by a new process, exactly the program `jax.jit` would trace,
under a key that changes with everything the trace depends on; traced inputs (jit, vmap, grad)
never use it, and with nothing configured it is plain `jax.jit`."""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdem
from jaxdem._runtime import config
from jaxdem._runtime import traces as _traces
from jaxdem._runtime.traces import PersistentJit, stable_repr
from jaxdem.studies._impact import ImpactConfig


def _power(n, x, y):
    """x**n + y, n static (a Python int): the exact value to check against."""
    return {"value": x**n + y, "n": jnp.asarray(n)}


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(_traces, "trace_folder", lambda: tmp_path)
    return tmp_path


def _counted(fun: PersistentJit) -> list:
    """Count `fun`'s exports (the traces it makes) in the returned list."""
    calls: list = []
    export = fun._export

    def counting(*args):
        calls.append(args)
        return export(*args)

    fun._export = counting
    return calls


def test_a_program_is_kept_on_disk_and_read_back_bit_for_bit(folder):
    x = np.linspace(0.5, 2.0, 5)
    y = jnp.asarray(np.arange(5.0))
    first = PersistentJit(_power, static_argnums=(0,))
    exports = _counted(first)
    out = first(3, x, y)
    np.testing.assert_allclose(out["value"], x**3 + np.arange(5.0), rtol=1e-15)
    assert int(out["n"]) == 3 and len(exports) == 1 and len(list(folder.iterdir())) == 1
    first(3, x + 1.0, y)  # other values, the same program: neither traced nor written again
    assert len(exports) == 1 and len(list(folder.iterdir())) == 1

    # A new process (a new function object): read from disk, not traced; the same numbers as
    # the plain `jax.jit`, bit for bit.
    second = PersistentJit(_power, static_argnums=(0,))
    again = _counted(second)
    plain = jax.jit(_power, static_argnums=0)(3, x, y)
    np.testing.assert_array_equal(second(3, x, y)["value"], plain["value"])
    assert again == []

    # Everything in the key makes a new program: the static argument, a shape, a dtype.
    second(2, x, y)
    second(3, x[:4], y[:4])
    second(3, x.astype(np.float32), y)
    assert len(again) == 3 and len(list(folder.iterdir())) == 4
    np.testing.assert_allclose(second(2, x, y)["value"], x**2 + np.arange(5.0), rtol=1e-15)


def test_traced_inputs_take_the_plain_jit(folder):
    """Under grad, vmap and jit the inputs are traced: the plain `jax.jit` runs (a program on
    disk has no derivative), and nothing is written."""
    fun = PersistentJit(_power, static_argnums=(0,))
    x = jnp.asarray(1.5)
    grad = jax.grad(lambda x: fun(3, x, 0.0 * x)["value"])(x)
    assert float(grad) == pytest.approx(3 * 1.5**2, rel=1e-15)
    xs = jnp.linspace(0.5, 2.0, 4)
    np.testing.assert_allclose(jax.vmap(lambda x: fun(2, x, x)["value"])(xs), xs**2 + xs)
    np.testing.assert_allclose(jax.jit(lambda x: fun(2, x, x)["value"])(xs), xs**2 + xs)
    # A Python scalar is not an array: plain jit too.
    assert float(fun(2, 3.0, 1.0)["value"]) == 10.0
    assert list(folder.iterdir()) == []
    with jax.disable_jit():
        assert float(fun(2, np.asarray(3.0), np.asarray(1.0))["value"]) == 10.0
    assert list(folder.iterdir()) == []


def test_a_damaged_file_is_traced_and_written_again(folder):
    x = np.asarray([1.0, 2.0])
    PersistentJit(_power, static_argnums=(0,))(2, x, x)
    (path,) = folder.iterdir()
    path.write_bytes(b"not a program")
    fun = PersistentJit(_power, static_argnums=(0,))
    exports = _counted(fun)
    np.testing.assert_array_equal(fun(2, x, x)["value"], x**2 + x)
    assert len(exports) == 1 and path.read_bytes() != b"not a program"


def test_the_environment_is_part_of_the_key(folder, monkeypatch):
    """A change of jaxdem's files (or of JAX, or of a setting that changes tracing) names
    another file: a stale program is never read."""
    x = np.asarray([1.0, 2.0])
    PersistentJit(_power, static_argnums=(0,))(2, x, x)
    fingerprint = _traces.environment_fingerprint()
    assert _traces._source_digest() in fingerprint and jax.__version__ in fingerprint
    assert "jax_enable_x64=True" in fingerprint
    monkeypatch.setattr(_traces, "environment_fingerprint", lambda: fingerprint + "edited")
    fun = PersistentJit(_power, static_argnums=(0,))
    exports = _counted(fun)
    fun(2, x, x)
    assert len(exports) == 1 and len(list(folder.iterdir())) == 2


def test_the_folder_is_the_configured_one():
    """This suite configures the caches (`tests/conftest.py`): the traced programs go into
    `jaxdem-traces/` inside JAX's compilation-cache folder."""
    compiled = jax.config.jax_compilation_cache_dir
    assert str(_traces.trace_folder()) == f"{compiled}/{_traces.TRACES_FOLDER}"
    assert jaxdem.configuration().trace_cache == _traces.trace_folder()


def test_with_nothing_configured_it_is_plain_jit(monkeypatch):
    """A process that never called `jaxdem.configure`: no folder, so every call is the plain
    `jax.jit` (the same numbers), no export is tried and nothing is kept."""
    monkeypatch.setattr(config, "APPLIED", config.Applied())
    assert _traces.trace_folder() is None
    fun = PersistentJit(_power, static_argnums=(0,))
    exports = _counted(fun)
    x = np.asarray([1.0, 2.0])
    np.testing.assert_array_equal(fun(2, x, x)["value"], x**2 + x)
    assert exports == [] and list(fun._programs.values()) == [None] and not fun._failures


def test_only_plain_data_is_keyed():
    """Static arguments name their program by their value, and only where that value means the
    same in every process: jaxdem's models and configurations, numbers, strings, tuples."""
    model = jaxdem.ContactModel.named("elastic-plastic")
    same = jaxdem.ContactModel.named("elastic-plastic")
    other = jaxdem.ContactModel.named("elastic-plastic", yield_law="printed")
    assert stable_repr(model) == stable_repr(same) is not None
    assert stable_repr(model) != stable_repr(other)
    config = ImpactConfig(model=model, max_steps=5000)
    assert stable_repr(config) != stable_repr(dataclasses.replace(config, max_steps=5001))
    assert stable_repr((("model", model), ("n", 3), ("rtol", 1e-3))) is not None
    assert stable_repr(1) != stable_repr(1.0) != stable_repr(True)

    @dataclasses.dataclass(frozen=True)
    class Theirs:  # a user's class: its source is not part of the key
        a: float = 1.0

    assert stable_repr(Theirs()) is None
    assert stable_repr((1, lambda x: x)) is None
    assert stable_repr({"f": np.sin}) is None


def test_an_impact_read_back_from_disk_is_the_traced_one(folder, monkeypatch):
    """`jaxdem.impact` of one impact runs the program kept on disk: the first function object
    traces and writes it, a second one (as a new process) reads it back instead of tracing and
    gives the same outcome bit for bit — without adhesion, the exact Hertz–Tsuji restitution."""
    from jaxdem.studies import _impact

    one = _impact._impact_one
    p = jaxdem.limestone(adhesion_force=0.0)
    outcomes, exports = [], []
    for _ in range(2):
        fresh = PersistentJit(one._fun, static_argnums=(0,), outputs=one._outputs)
        exports.append(_counted(fresh))
        monkeypatch.setattr(_impact, "_impact_one", fresh)
        outcomes.append(jaxdem.impact(p, 1.0, "elastic"))
        (program,) = fresh._programs.values()
        assert program is not None
    assert [len(e) for e in exports] == [1, 0]  # traced once, then read from disk
    traced, read_back = outcomes
    exact = float(jaxdem.restitution_from_damping(p.alpha_d))
    assert float(read_back.restitution) == pytest.approx(exact, rel=1e-6)
    for name in ("restitution", "max_overlap", "contact_time", "energy_damping", "n_steps"):
        np.testing.assert_array_equal(getattr(read_back, name), getattr(traced, name), err_msg=name)


def _interleaved(a, n, b, m):
    """Static n and m between the arrays: a**n - m*b."""
    return a**n - m * b


def test_static_arguments_between_the_arrays_and_the_key_in_memory(folder):
    fun = PersistentJit(_interleaved, static_argnums=(1, 3))
    exports = _counted(fun)
    a, b = np.asarray([2.0, 3.0]), np.asarray([1.0, 5.0])
    np.testing.assert_array_equal(fun(a, 3, b, 2), a**3 - 2 * b)
    np.testing.assert_array_equal(fun(a, 2, b, 3), a**2 - 3 * b)
    # 2 and 2.0 are equal values of different types: two programs, as for `jax.jit`.
    np.testing.assert_array_equal(fun(a, 2, b, 3.0), a**2 - 3.0 * b)
    assert len(exports) == 3
    # A setting that changes a trace is part of the key in memory too.
    with jax.default_matmul_precision("highest"):
        fun(a, 3, b, 2)
    assert len(exports) == 4 and len(list(folder.iterdir())) == 4


def test_an_export_failure_is_reported_and_a_real_error_is_not_hidden(folder, monkeypatch):
    fun = PersistentJit(_power, static_argnums=(0,))

    def refuse(*args):
        raise ValueError("cannot export this")

    monkeypatch.setattr(fun, "_export", refuse)
    x = np.asarray([1.0, 2.0])
    with pytest.warns(RuntimeWarning, match="not kept on disk.*cannot export this"):
        out = fun(2, x, x)
    np.testing.assert_array_equal(out["value"], x**2 + x)  # the plain jit's answer

    def broken(n, x):
        return x[:, None] @ x[:, None]  # a shape error while tracing: the user's error

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no "not kept on disk" warning on top of it
        with pytest.raises(TypeError):
            PersistentJit(broken, static_argnums=(0,))(2, x)


_DEVICES = """
import os, pathlib, sys
os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
import jax, jax.numpy as jnp, numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxdem._runtime import traces as _traces
folder = pathlib.Path(sys.argv[1])
_traces.trace_folder = lambda: folder
fun = _traces.PersistentJit(lambda n, x: x**n, static_argnums=(0,))
x = np.arange(4.0)
split = jax.device_put(x, NamedSharding(Mesh(np.array(jax.devices()), ("b",)), PartitionSpec("b")))
assert len(split.sharding.device_set) == 2
np.testing.assert_array_equal(fun(2, split), x**2)
print(len(list(folder.iterdir())), end=" ")
np.testing.assert_array_equal(fun(2, jax.device_put(x, jax.devices()[1])), x**2)
print(len(list(folder.iterdir())))
"""


def test_only_inputs_on_one_device_are_kept(tmp_path):
    """With two devices, a batch split over both runs the plain jit (the program on disk is for
    one device) and writes nothing; a batch on one device reads or writes its program."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _DEVICES, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["0", "1"]
