"""Compile once per machine: jaxdem turns on JAX's persistent compilation cache on import."""

from __future__ import annotations

import os
import subprocess
import sys

_SHOW = "import jax, jaxdem; print(jax.config.jax_compilation_cache_dir)"


def _folder(tmp_path, **env) -> str:
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION", "JAXDEM"))}
    proc = subprocess.run(
        [sys.executable, "-c", _SHOW],
        env={**clean, "HOME": str(tmp_path), **env},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_cache_folder_default_override_and_off_switch(tmp_path):
    xdg = tmp_path / "xdg"
    assert _folder(tmp_path, XDG_CACHE_HOME=str(xdg)) == str(xdg / "jaxdem" / "xla")
    assert (xdg / "jaxdem" / "xla").is_dir()
    mine = tmp_path / "mine"
    assert _folder(tmp_path, JAXDEM_CACHE_DIR=str(mine)) == str(mine)
    assert _folder(tmp_path, JAXDEM_COMPILATION_CACHE="off") == "None"
    # A folder JAX already has (the user's) is kept.
    theirs = tmp_path / "theirs"
    assert _folder(tmp_path, JAX_COMPILATION_CACHE_DIR=str(theirs)) == str(theirs)
