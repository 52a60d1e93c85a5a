"""jaxdem's runtime settings (`jaxdem._runtime`): importing jaxdem changes nothing of the process;
`jaxdem.configure` opts in to JAX's persistent compilation cache (compile once per machine),
the traced programs kept on disk, XLA:CPU's small-loop kernels (one function per Gear loop) and
its elemental emitters; every `JAXDEM_*` variable is read and validated in one place."""

from __future__ import annotations

import ast
import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np
import pytest

import jaxdem
from jaxdem._runtime import config, xla

PACKAGE = pathlib.Path(jaxdem.__file__).resolve().parent

#: The variables jaxdem reads, and a bad value of each.
BAD_VALUES = {
    "JAXDEM_COMPILATION_CACHE": "maybe",
    "JAXDEM_CACHE_DIR": None,  # a file, not a folder (made in the test)
    "JAXDEM_TRACE_CACHE": "2",
    "JAXDEM_XLA_LOOPS": "fast",
    "JAXDEM_XLA_EMITTERS": "llvm",
    "JAXDEM_THREADS": "0",
}


def _child(code: str, unset: tuple[str, ...], *argv: str, **env) -> str:
    """The last line a fresh Python process prints running `code`, with the variables starting
    with `unset` removed from its environment and `env` added."""
    clean = {k: v for k, v in os.environ.items() if not k.startswith(unset)}
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv],
        env={**clean, **env},
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip().rsplit("\n", 1)[-1]


# A while loop whose body moves 8 kB per iteration: above XLA's default small-loop threshold
# (1 KiB), below jaxdem's. XLA marks a loop it compiles as one function `xla_cpu_small_call`.
_LOOP = """
def small_call():
    import jax, jax.numpy as jnp
    def loop(x, n):
        body = lambda c: (c[0] + 1, jnp.sin(c[1]) + 0.5 * c[1])
        return jax.lax.while_loop(lambda c: c[0] < n, body, (0, x))[1]
    return "xla_cpu_small_call" in jax.jit(loop).lower(jnp.ones(1000), 10).compile().as_text()
"""

_IMPORT = (
    _LOOP
    + """
import json, os, jax
env, values = dict(os.environ), jax.config.values
import jaxdem, jaxdem.integrate, jaxdem.paper, jaxdem.cli._main
changed_env = sorted(k for k in set(env) | set(os.environ) if env.get(k) != os.environ.get(k))
changed = sorted(k for k in values if jax.config.values[k] != values[k])
print(json.dumps([changed_env, changed, repr(jaxdem.configuration()), small_call()]))
"""
)


def test_importing_jaxdem_changes_nothing_of_the_process(tmp_path):
    """A fresh process, every `JAXDEM_*` variable set to ask for something: importing jaxdem
    (and its lazily imported namespaces, and the command line's module) leaves every
    environment variable and every `jax.config` value as it was, makes no folder, and XLA
    compiles the loop kernel by kernel (its default)."""
    asks = {
        "JAXDEM_COMPILATION_CACHE": "on",
        "JAXDEM_CACHE_DIR": str(tmp_path / "cache"),
        "JAXDEM_TRACE_CACHE": "on",
        "JAXDEM_XLA_LOOPS": "4096",
        "JAXDEM_XLA_EMITTERS": "elemental",
        "JAXDEM_THREADS": "2",
    }
    out = _child(_IMPORT, ("JAX", "XLA_FLAGS"), HOME=str(tmp_path), **asks)
    changed_env, changed_config, configuration, small_call = json.loads(out)
    assert changed_env == [] and changed_config == []
    assert configuration == (
        "Configuration(cache_dir=None, trace_cache=None, xla_loops=None, "
        "xla_emitters='fusion', threads=2)"  # JAXDEM_THREADS is read (it changes nothing)
    )
    assert small_call is False
    assert list(tmp_path.iterdir()) == []


_CONFIGURE = (
    _LOOP
    + """
import json, os, sys, warnings, jax, jaxdem
first = jaxdem.configure()
flags = os.environ.get("XLA_FLAGS", "")
def cache():
    return [jax.config.jax_compilation_cache_dir,
            jax.config.jax_persistent_cache_min_compile_time_secs]
before = cache()
small = small_call()  # the backend starts here
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    late = jaxdem.configure(xla_loops=False, cache_dir=False)
print(json.dumps([repr(first), flags, before, small, repr(late), os.environ.get("XLA_FLAGS"),
                  cache(), [str(w.message) for w in caught]]))
"""
)


def test_configure_switches_on_what_it_says_before_the_backend_starts(tmp_path):
    """`jaxdem.configure()` in a fresh process: JAX's compilation cache in the default folder
    (programs compiling in 0.5 s or more kept), the trace cache inside it, XLA's small-loop
    kernels (the loop compiles as one function); after the first computation XLA's flags stay
    (a warning says so), while the cache is given back to JAX as it was."""
    out = _child(_CONFIGURE, ("JAX", "XLA_FLAGS"), HOME=str(tmp_path))
    first, flags, cache, small, late, flags_after, cache_after, warned = json.loads(out)
    folder = tmp_path / ".cache" / "jaxdem" / "xla"
    assert first == (
        f"Configuration(cache_dir={str(folder)!r}, trace_cache="
        f"PosixPath({str(folder / 'jaxdem-traces')!r}), xla_loops={xla.LOOP_THRESHOLD}, "
        "xla_emitters='fusion', threads=None)"
    )
    assert flags == xla.loop_flag(xla.LOOP_THRESHOLD) == flags_after
    assert cache == [str(folder), 0.5] and folder.is_dir()
    assert small is True
    assert cache_after == [None, 1.0]  # JAX's defaults, as before jaxdem set them
    assert late == (
        "Configuration(cache_dir=None, trace_cache=None, "
        f"xla_loops={xla.LOOP_THRESHOLD}, xla_emitters='fusion', threads=None)"
    )
    (message,) = warned
    assert "after JAX started its backend" in message and "still set" in message


_MOVE = """
import json, pathlib, sys, jax, jax.numpy as jnp, jaxdem
root = pathlib.Path(sys.argv[1])
def compiled_in(folder, fun):
    jaxdem.configure(cache_dir=folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # keep even these
    jax.jit(fun)(jnp.ones(3)).block_until_ready()
compiled_in(root / "a", jnp.sin)
compiled_in(root / "b", jnp.cos)
jaxdem.configure(cache_dir=False)
jax.jit(jnp.tan)(jnp.ones(3)).block_until_ready()
print(json.dumps([sorted(p.name.split("-")[0] for p in (root / f).iterdir()) for f in "ab"]))
"""


def test_a_new_cache_folder_takes_effect_after_the_first_compilation(tmp_path):
    """JAX opens its compilation cache once, at the first compilation with a folder: a folder
    `configure` moves to afterwards is used by the next compilation (and `cache_dir=False`
    stops the caching), not ignored while JAX keeps writing into the first one."""
    a, b = json.loads(_child(_MOVE, ("JAX", "XLA_FLAGS"), str(tmp_path), HOME=str(tmp_path)))
    assert "jit_sin" in a and "jit_cos" not in a and "jit_tan" not in a
    assert b == ["jit_cos"]


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """This process as if `configure` had never run: no record, no `JAXDEM_*` variable, no
    `XLA_FLAGS`, no compilation-cache folder, HOME in `tmp_path`, JAX's backend not started;
    all of it (and JAX's two cache settings, and the cache it opens) put back afterwards."""
    from jax._src import xla_bridge

    monkeypatch.setattr(config, "APPLIED", config.Applied())
    for key in list(os.environ):
        if key.startswith(("JAXDEM_", "XLA_FLAGS", "XDG_CACHE_HOME")):
            monkeypatch.delenv(key)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda: False)
    names = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")
    before = {name: jax.config.values[name] for name in names}
    jax.config.update(names[0], None)
    jax.config.update(names[1], 1.0)
    yield tmp_path
    from jax.experimental.compilation_cache import compilation_cache

    for name, value in before.items():
        jax.config.update(name, value)
    compilation_cache.reset_cache()  # the suite's folder opened again at the next compilation


def test_the_cache_folder_default_override_and_off_switch(fresh, monkeypatch):
    xdg = fresh / "xdg"
    monkeypatch.setenv("XDG_CACHE_HOME", str(xdg))
    got = jaxdem.configure()
    assert got.cache_dir == str(xdg / "jaxdem" / "xla")
    assert got.trace_cache == xdg / "jaxdem" / "xla" / "jaxdem-traces"
    assert (xdg / "jaxdem" / "xla").is_dir()
    mine = fresh / "mine"
    monkeypatch.setenv("JAXDEM_CACHE_DIR", str(mine))
    assert jaxdem.configure(cache_dir=True).cache_dir == str(xdg / "jaxdem" / "xla")
    jaxdem.configure(cache_dir=False)  # given back: JAX has no folder again
    assert jax.config.jax_compilation_cache_dir is None
    assert jaxdem.configure(cache_dir=True).cache_dir == str(mine)
    monkeypatch.setenv("JAXDEM_TRACE_CACHE", "off")
    got = jaxdem.configure()
    assert got.cache_dir == str(mine) and got.trace_cache is None
    # An explicit folder beats JAX's own; JAXDEM_COMPILATION_CACHE=off switches both off.
    there = fresh / "there"
    assert jaxdem.configure(cache_dir=there, trace_cache=True).trace_cache == (
        there / "jaxdem-traces"
    )
    monkeypatch.setenv("JAXDEM_COMPILATION_CACHE", "off")
    config.APPLIED.given.clear()  # as a new process that reads the variable
    got = jaxdem.configure()
    assert got.cache_dir is None and got.trace_cache is None
    with pytest.raises(ValueError, match="trace_cache=True needs a compilation cache"):
        jaxdem.configure(trace_cache=True)


def test_a_folder_jax_already_has_is_kept(fresh):
    theirs = fresh / "theirs"
    jax.config.update("jax_compilation_cache_dir", str(theirs))
    got = jaxdem.configure()
    assert got.cache_dir == str(theirs) and got.trace_cache == theirs / "jaxdem-traces"
    assert jax.config.jax_persistent_cache_min_compile_time_secs == 1.0  # theirs too
    jaxdem.configure(cache_dir=False)  # not jaxdem's to give back: left alone
    assert jax.config.jax_compilation_cache_dir == str(theirs)
    assert jaxdem.configuration().trace_cache is None


def test_small_loop_kernel_settings(fresh, monkeypatch):
    """The loop flag as `configure` sets it, on the flags it finds; an argument given once is
    kept by later calls, a flag of the user's is never touched."""
    ours = xla.loop_flag(xla.LOOP_THRESHOLD)
    jaxdem.configure(cache_dir=False)
    assert os.environ["XLA_FLAGS"] == ours
    assert jaxdem.configure(xla_loops=4096).xla_loops == 4096
    assert os.environ["XLA_FLAGS"] == xla.loop_flag(4096)
    assert jaxdem.configure().xla_loops == 4096  # kept
    jaxdem.configure(xla_loops=False)
    assert "XLA_FLAGS" not in os.environ
    config.APPLIED.given.clear()
    monkeypatch.setenv("JAXDEM_XLA_LOOPS", "2048")
    assert jaxdem.configure().xla_loops == 2048
    monkeypatch.setenv("JAXDEM_XLA_LOOPS", "off")
    assert jaxdem.configure().xla_loops is None and "XLA_FLAGS" not in os.environ
    # Added to flags of the user's, and taken out again without them.
    monkeypatch.delenv("JAXDEM_XLA_LOOPS")
    mine = "--xla_force_host_platform_device_count=2"
    monkeypatch.setenv("XLA_FLAGS", mine)
    jaxdem.configure()
    assert os.environ["XLA_FLAGS"] == f"{mine} {ours}"
    jaxdem.configure(xla_loops=False)
    assert os.environ["XLA_FLAGS"] == mine
    # Backend options of the user's are left as they are.
    theirs = xla.loop_flag(0)
    monkeypatch.setenv("XLA_FLAGS", theirs)
    assert jaxdem.configure(xla_loops=True).xla_loops == 0 and os.environ["XLA_FLAGS"] == theirs


def test_too_late_changes_nothing_and_says_so(fresh, monkeypatch):
    from jax._src import xla_bridge

    jaxdem.configure(cache_dir=False, xla_loops=False)
    monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda: True)
    with pytest.warns(RuntimeWarning, match="not set: .*small-loop kernels"):
        assert jaxdem.configure(xla_loops=True).xla_loops is None
    assert "XLA_FLAGS" not in os.environ
    # The request was not applied, so it is not kept: a later call has nothing to warn of.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        jaxdem.configure(threads=2)


def test_elemental_emitter_settings(fresh, monkeypatch):
    """The emitter flag: only when asked for, with a jaxlib it was measured with (XLA stops a
    process on a flag it does not know), never over a choice of the user's."""

    def flags_after(series=(0, 10), xla_flags=None, **kwargs):
        monkeypatch.setattr(xla, "EMITTER_JAXLIBS", ((0, 10),))
        monkeypatch.setattr(xla, "_jaxlib_series", lambda: series)
        monkeypatch.setattr(config, "APPLIED", config.Applied())
        if xla_flags is None:
            monkeypatch.delenv("XLA_FLAGS", raising=False)
        else:
            monkeypatch.setenv("XLA_FLAGS", xla_flags)
        got = jaxdem.configure(cache_dir=False, xla_loops=False, **kwargs)
        flags = os.environ.get("XLA_FLAGS", "")
        assert got.xla_emitters == ("elemental" if xla.EMITTER_FLAG in flags.split() else "fusion")
        return flags

    ask = {"xla_emitters": "elemental"}
    assert flags_after() == ""  # not asked for
    assert flags_after(**ask) == xla.EMITTER_FLAG
    monkeypatch.setenv("JAXDEM_XLA_EMITTERS", "elemental")
    assert flags_after() == xla.EMITTER_FLAG
    assert flags_after(xla_emitters="fusion") == ""
    mine = "--xla_force_host_platform_device_count=2"
    assert flags_after(xla_flags=mine) == f"{mine} {xla.EMITTER_FLAG}"
    theirs = "--xla_cpu_use_fusion_emitters=true"
    assert flags_after(xla_flags=theirs) == theirs
    assert flags_after(series=(0, 4)) == ""
    assert flags_after(series=None) == ""


def test_threads_setting(fresh, monkeypatch):
    """`JAXDEM_THREADS`, read when used; a number given to `configure` beats it."""
    from jaxdem._runtime import threads as _chunks

    assert config.threads() is None and _chunks.host_threads() >= 1
    monkeypatch.setenv("JAXDEM_THREADS", "3")
    assert config.threads() == 3 and jaxdem.configuration().threads == 3
    assert jaxdem.configure(cache_dir=False, threads=np.int64(2)).threads == 2
    assert config.threads() == 2 and type(config.threads()) is int
    if jax.default_backend() == "cpu" and jax.device_count() == 1:  # else no host threads
        assert _chunks.host_threads() == 2


def test_bad_arguments_are_refused_naming_them(fresh):
    for bad in [
        {"threads": 0},
        {"threads": 1.5},
        {"threads": True},
        {"xla_loops": -1},
        {"xla_loops": "fast"},
        {"xla_emitters": "llvm"},
        {"trace_cache": "yes"},
        {"cache_dir": 3},
        {"cache_dir": ""},
    ]:
        (name,) = bad
        with pytest.raises(ValueError, match=f"^{name} must be"):
            jaxdem.configure(**bad)
    assert config.APPLIED == config.Applied()  # nothing applied
    assert "XLA_FLAGS" not in os.environ


@pytest.mark.parametrize("name", sorted(BAD_VALUES))
def test_a_bad_variable_is_refused_naming_it(name, fresh, monkeypatch, capsys):
    """Each `JAXDEM_*` variable with a bad value: `configure` refuses it (`ValueError` naming
    it), and so does the command line (one line, exit status 2), before anything is set."""
    from jaxdem.cli._main import main

    value = BAD_VALUES[name]
    if value is None:
        value = str(fresh / "a-file")
        pathlib.Path(value).write_text("")
    monkeypatch.setenv(name, value)
    with pytest.raises(ValueError, match=f"^{name} must"):
        jaxdem.configure()
    assert main(["impact", "--v0", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"jaxdem: error: {name} must") and err.count("\n") == 1
    assert config.APPLIED == config.Applied() and "XLA_FLAGS" not in os.environ


def test_every_variable_is_read_in_the_config_module_only():
    """A `JAXDEM_*` name appears as a string in the code (docstrings aside) of
    `jaxdem/_runtime/config.py` only, and that module reads exactly the six variables."""
    readers = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):  # docstrings are text, not reads
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
                if isinstance(body[0].value, ast.Constant):
                    body[0].value.value = None
        names = {
            n.value
            for n in ast.walk(tree)
            if isinstance(n, ast.Constant)
            and isinstance(n.value, str)
            and n.value.startswith("JAXDEM_")
            and n.value.rstrip("_").isupper()
            and " " not in n.value
        }
        if names:
            readers[path.relative_to(PACKAGE).as_posix()] = names
    assert readers == {"_runtime/config.py": set(BAD_VALUES)}


# The command line's `main` in a new process, counting the traces of the lone impact's kernel.
_CLI = """
import contextlib, io, json, sys
from jaxdem.studies import _impact
from jaxdem.cli._main import main
kernel, exports = _impact._impact_one, []
export = kernel._export
kernel._export = lambda *args: (exports.append(args), export(*args))[1]
with contextlib.redirect_stdout(io.StringIO()) as out:
    code = main(["impact", "--v0", sys.argv[1], "--json"])
kept = [program is not None for program in kernel._programs.values()]
print(json.dumps([code, len(exports), kept, json.loads(out.getvalue())["v0"]]))
"""


def test_the_command_line_starts_warm():
    """`jaxdem impact` in two new processes on this suite's cache folder (`tests/conftest.py`):
    the command line asks for the caches itself (`main` calls `configure`; importing jaxdem
    would not), so the first process keeps the impact's traced program on disk (traced and
    written, or read if there already), and the second reads it back: it traces nothing."""
    unset = ("JAXDEM_CACHE_DIR", "JAXDEM_COMPILATION", "JAXDEM_TRACE")
    first = json.loads(_child(_CLI, unset, "0.7"))
    second = json.loads(_child(_CLI, unset, "0.8"))
    assert first[0] == 0 and first[1] <= 1 and first[2] == [True] and first[3] == 0.7
    assert second == [0, 0, [True], 0.8]


_DEFAULT_CODEGEN = """
import json, jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
import jaxdem
batch = jaxdem.impact(jaxdem.limestone(alpha_d=jnp.asarray([0.0, 0.3])), 1.0, "elastic-plastic")
one = jaxdem.impact(jaxdem.limestone(alpha_d=0.3), 1.0, "elastic-plastic")
print(json.dumps([[float(x) for x in batch.restitution], [int(x) for x in batch.n_steps],
                  float(one.restitution), int(one.n_steps)]))
"""


def test_a_process_that_configures_nothing_gives_the_suites_numbers():
    """The suite compiles with `configure`'s small-loop kernels and the elemental emitters; a
    program that configures nothing, with XLA's defaults (kernel by kernel, fusion emitters)
    and no cache of jaxdem's. The same yielding, detaching impacts (a batch and one alone) in
    such a child: the same steps and restitutions to round-off."""
    import jax.numpy as jnp

    if xla._jaxlib_series() in xla.EMITTER_JAXLIBS:
        assert xla.EMITTER_FLAG in os.environ["XLA_FLAGS"].split()  # two codegens are compared
    assert xla.loop_threshold() == xla.LOOP_THRESHOLD

    batch = jaxdem.impact(jaxdem.limestone(alpha_d=jnp.asarray([0.0, 0.3])), 1.0, "elastic-plastic")
    one = jaxdem.impact(jaxdem.limestone(alpha_d=0.3), 1.0, "elastic-plastic")
    out = _child(_DEFAULT_CODEGEN, ("XLA_FLAGS", "JAXDEM_XLA"))
    e_batch, n_batch, e_one, n_one = json.loads(out)
    assert n_batch == [int(x) for x in batch.n_steps] and n_one == int(one.n_steps)
    np.testing.assert_allclose(e_batch, np.asarray(batch.restitution), rtol=1e-12)
    assert e_one == pytest.approx(float(one.restitution), rel=1e-12)
    assert bool(np.all(np.asarray(batch.yielded))) and bool(one.yielded)
