"""Nothing lost, every bad input a clear message (issue 31, items 3 and 5).

Each case is the command line a user would type; each asserts the exit status (2), that the
message names the path or parameter at fault, and that every file that was there before is
still there byte for byte. The refusals come before any work: the functions that would do it
(`sweep`, `impact`, the v_cs search, the fit) are replaced by ones that fail the test if
called. Only three tests solve impacts, all on the elastic law's cheapest settings.

- Outputs: a folder jaxdem did not write is never written into or emptied (not even with
  `--overwrite`), nor is a stale `OUT.partial/` that is not jaxdem's; an existing file is
  replaced only with `--overwrite`; paths under a file, onto a folder, in a missing or
  read-only folder are refused; a second run on one `--out` is refused naming the first (pid);
  a grid too large for memory or disk is refused with the estimate; `impact --plot` keeps its
  printed result when the plot cannot be written.
- `fit`: a parameter the law does not use, one named twice, data that cannot determine it
  (every impact sticks; e independent of it), duplicate columns, ragged rows (by line), non-UTF-8
  refused; a UTF-8 byte-order mark accepted.
- Material files and units: the file and the key named; a unit without a number refused.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from jaxdem.cli._main import main


def _snapshot(root) -> dict[str, bytes]:
    """Every file under `root` (path -> bytes), to compare before and after."""
    return {
        os.path.relpath(os.path.join(d, f), root): open(os.path.join(d, f), "rb").read()
        for d, _, files in os.walk(root)
        for f in files
    }


@pytest.fixture
def no_work(monkeypatch):
    """Every function that would compute fails the test if a refused command reaches it: in
    `jaxdem.studies`, where the command line takes them from, and in their own modules."""
    import jaxdem.studies
    import jaxdem.studies._curve_fit
    import jaxdem.studies._impact
    import jaxdem.studies._sweep
    import jaxdem.studies._vcs

    def forbidden(*args, **kwargs):
        raise AssertionError("the command did work before refusing its input")

    for module, name in [
        (jaxdem.studies._sweep, "sweep"),
        (jaxdem.studies._sweep, "sweep_to_zarr"),
        (jaxdem.studies._impact, "impact"),
        (jaxdem.studies._vcs, "critical_sticking_velocity"),
        (jaxdem.studies._curve_fit, "fit_restitution_curve"),
    ]:
        monkeypatch.setattr(module, name, forbidden)
        monkeypatch.setattr(jaxdem.studies, name, forbidden)


def test_the_no_work_guard_catches_work(no_work):
    """The guard itself: a valid command that computes is caught by it."""
    with pytest.raises(AssertionError, match="did work"):
        main(["impact", "--model", "elastic", "--v0", "1", "--json"])


def _refused(capsys, argv, *named):
    """Run `argv`; assert exit status 2 and that the one-line message names each of `named`."""
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for text in named:
        assert text in err, (text, err)
    return err


SWEEP = ["sweep", "--model", "elastic", "--v0-range", "1:2:3", "--no-progress"]


def test_existing_outputs_are_refused_and_survive(tmp_path, capsys, no_work, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results.zarr").mkdir()
    (tmp_path / "results.zarr" / "thesis.tex").write_text("my thesis\n")
    (tmp_path / "t.csv.partial").mkdir()
    (tmp_path / "t.csv.partial" / "notes.txt").write_text("not jaxdem's\n")
    (tmp_path / "t.csv.partial" / "chunk_00000.npz").write_bytes(b"someone else's")
    (tmp_path / "old.csv").write_text("v0,e\n1,0.5\n")
    (tmp_path / "old.png").write_bytes(b"\x89PNG old plot")
    (tmp_path / "a_file").write_text("a file\n")
    (tmp_path / "folder.csv").mkdir()
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "data.csv").write_text("v0,e\n1,0.5\n2,0.4\n3,0.3\n")
    before = _snapshot(tmp_path)
    # Issue 31 case 3: an existing folder with other files, even with --overwrite.
    for extra in ([], ["--overwrite"]):
        _refused(capsys, [*SWEEP, "--out", "results.zarr", *extra], "'results.zarr'", "not write")
        _refused(capsys, [*SWEEP, "--out", "results.zarr/", *extra], "results.zarr", "not write")
    # A stale OUT.partial/ that is not jaxdem's: never taken over, never deleted.
    for extra in ([], ["--overwrite"]):
        _refused(capsys, [*SWEEP, "--out", "t.csv", *extra], "'t.csv.partial'", "not written")
    # An existing file is replaced only with --overwrite: every command that writes.
    _refused(capsys, [*SWEEP, "--out", "old.csv"], "'old.csv' exists", "--overwrite")
    _refused(capsys, [*SWEEP, "--out", "new.npz", "--out", "old.csv"], "'old.csv' exists")
    vcs = ["vcs", "--model", "elastic", "--r-eff-range", "1e-7,1e-6", "--no-progress"]
    _refused(capsys, [*vcs, "--out", "old.csv"], "'old.csv' exists", "--overwrite")
    impact = ["impact", "--model", "elastic", "--v0", "1"]
    _refused(capsys, [*impact, "--plot", "old.png"], "--plot 'old.png' exists", "--overwrite")
    _refused(capsys, ["fit", "data.csv", "--plot", "old.png"], "--plot 'old.png' exists")
    # Case 8: under a file, onto a folder, in a missing folder.
    _refused(capsys, [*SWEEP, "--out", "a_file/t.csv"], "a_file", "is a file, not a folder")
    _refused(capsys, [*SWEEP, "--out", "folder.csv"], "'folder.csv' is a folder")
    _refused(capsys, [*SWEEP, "--out", "missing/t.csv"], "missing", "does not exist")
    _refused(capsys, [*SWEEP, "--out", "a_file.zarr/x.zarr"], "does not exist")
    _refused(capsys, [*impact, "--plot", "a_file/p.png"], "--plot", "is a file, not a folder")
    _refused(capsys, [*impact, "--plot", "folder.png"], "--plot 'folder.png' is a folder")
    _refused(capsys, [*vcs, "--out", "folder.csv"], "'folder.csv' is a folder")
    assert _snapshot(tmp_path) == before
    assert sorted(os.listdir(tmp_path)) == sorted(
        {p.split(os.sep)[0] for p in before} | {"folder.csv", "folder.png"}
    )


def test_read_only_folder_is_refused_before_any_work(tmp_path, capsys, no_work, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "keep.txt").write_text("kept\n")
    folder.chmod(0o555)
    try:
        if os.geteuid() == 0:  # root writes anywhere: make the folder read-only for it too
            real = os.access
            monkeypatch.setattr(
                os, "access", lambda p, mode, **kw: str(p) != str(folder) and real(p, mode, **kw)
            )
        out = str(folder / "t.csv")
        _refused(capsys, [*SWEEP, "--out", out], str(folder), "not writable")
        plot = str(folder / "p.png")
        _refused(capsys, ["impact", "--v0", "1", "--plot", plot], "--plot", "not writable")
    finally:
        folder.chmod(0o755)
    assert os.listdir(folder) == ["keep.txt"]


def test_a_grid_too_large_is_refused_with_its_estimate(tmp_path, capsys, no_work, monkeypatch):
    """Issue 31 case 4: 1e9 impacts is refused at once, the range never made."""
    import jaxdem.studies._sweep as sw

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sw, "available_memory", lambda: 16 * 10**9)
    argv = ["sweep", "--model", "elastic", "--v0-range", "1:10:1000000000", "--no-progress"]
    # In memory: at least the inputs and outcomes, 8 bytes each, per impact.
    err = _refused(capsys, [*argv, "--out", "x.csv"], "1000000000 impacts", "of memory")
    gigabytes = float(err.split("needs about ")[1].split(" GB")[0])
    assert gigabytes >= 1e9 * 8 * (sw.N_INPUTS + len(sw.OUTCOME_COLUMNS)) / 1e9
    # Streamed to Zarr it holds one block (and the axes) in memory, but needs its disk:
    # 1e5 impacts, 8 bytes an outcome, on a disk with 1 MB free.
    monkeypatch.setattr(sw, "free_disk", lambda path: 10**6)
    argv[4] = "1:10:100000"
    err = _refused(capsys, [*argv, "--out", "x.zarr"], "100000 impacts", "on disk")
    assert "'x.zarr'" in err and "1 MB free" in err
    megabytes = float(err.split("needs about ")[1].split(" MB")[0])
    assert megabytes >= 1e5 * 8 * len(sw.OUTCOME_COLUMNS) / 1e6
    assert os.listdir(tmp_path) == []


def test_a_second_run_on_one_output_is_refused_naming_the_first(tmp_path, capsys, no_work):
    """Issue 31 case 9: the lock names the run that holds it; a dead run's lock is taken over."""
    from jaxdem.io import OutputLock

    out = tmp_path / "t.csv"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from jaxdem.io import OutputLock; "
            f"lock = OutputLock({str(out)!r}); print('locked', flush=True); time.sleep(120)",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        for argv in ([*SWEEP, "--out", str(out)], [*SWEEP, "--out", str(out), "--overwrite"]):
            err = _refused(capsys, argv, str(out), "being written by another jaxdem run")
            assert f"pid {holder.pid} " in err
        vcs = ["vcs", "--model", "elastic", "--r-eff-range", "1e-7,1e-6", "--out", str(out)]
        _refused(capsys, vcs, f"pid {holder.pid} ")
    finally:
        holder.kill()
        holder.wait()
    assert not out.exists()
    # The holder died (killed: its lock file is left, its flock released): taken over.
    lock = OutputLock(out)
    try:
        assert lock.stale is not None and lock.stale["pid"] == holder.pid
    finally:
        lock.release()
    assert not (tmp_path / "t.csv.lock").exists()
    # A file of that name that is not a lock is never overwritten.
    (tmp_path / "t.csv.lock").write_text("my notes\n")
    _refused(capsys, [*SWEEP, "--out", str(out)], "t.csv.lock", "not a jaxdem lock file")
    assert (tmp_path / "t.csv.lock").read_text() == "my notes\n"


#: The cheapest sweep whose program `test_io.py` compiles too (the elastic law, no adhesion).
SMALL = ["sweep", "--model", "elastic", "--adhesion-force", "0", "--no-progress"]
SMALL += ["--v0-range", "0.1:3:3", "--alpha-d-range", "0.5,0.1", "--chunk-size", "4"]


def test_overwrite_replaces_only_what_jaxdem_wrote(tmp_path, capsys):
    """With --overwrite a file is replaced whole; a Zarr store jaxdem wrote is replaced only
    while it holds nothing else; the folder around the outputs is left as it was."""
    (tmp_path / "notes.txt").write_text("mine\n")
    table, store = str(tmp_path / "t.csv"), str(tmp_path / "s.zarr")
    assert main([*SMALL, "--out", table]) == 0
    first = open(table, "rb").read()
    with open(table, "ab") as f:
        f.write(b"an edit\n")
    edited = open(table, "rb").read()
    _refused(capsys, [*SMALL, "--out", table], "exists", "--overwrite")
    assert open(table, "rb").read() == edited
    assert main([*SMALL, "--out", table, "--overwrite"]) == 0
    assert open(table, "rb").read() == first  # the same sweep, written anew
    # The Zarr store: jaxdem's marker is in it; refused without --overwrite.
    assert main([*SMALL, "--out", store]) == 0
    assert os.path.isfile(os.path.join(store, ".jaxdem-owned"))
    capsys.readouterr()
    _refused(capsys, [*SMALL, "--out", store], "exists", "--overwrite")
    (tmp_path / "s.zarr" / "my_analysis.py").write_text("print(1)\n")
    before = _snapshot(tmp_path)
    _refused(capsys, [*SMALL, "--out", store, "--overwrite"], "my_analysis.py", "did not write")
    assert _snapshot(tmp_path) == before
    os.remove(tmp_path / "s.zarr" / "my_analysis.py")
    assert main([*SMALL, "--out", store, "--overwrite"]) == 0
    capsys.readouterr()
    assert sorted(os.listdir(tmp_path)) == ["notes.txt", "s.zarr", "t.csv"]
    assert (tmp_path / "notes.txt").read_text() == "mine\n"


def test_impact_keeps_its_result_when_the_plot_cannot_be_written(tmp_path, capsys, monkeypatch):
    """Issue 31 case 8: the disk fills while the plot is written: the result is printed, the
    error names the plot, no half-written file is left, an old plot is kept whole."""
    import errno
    import json

    import jaxdem.plot

    def full_disk(fig, path):
        with open(path, "wb") as f:
            f.write(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(jaxdem.plot, "save_figure", full_disk)
    old = tmp_path / "p.png"
    old.write_bytes(b"\x89PNG the old plot")
    argv = ["impact", "--model", "elastic", "--v0", "1", "--alpha-d", "0", "--adhesion-force"]
    argv += ["0", "--json", "--plot", str(old), "--overwrite"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["status"] == "detached"
    assert abs(result["restitution"] - 1.0) < 1e-3  # elastic, undamped, no adhesion: e = 1
    assert f"--plot {str(old)!r}: cannot write it: {os.strerror(errno.ENOSPC)}" in captured.err
    assert old.read_bytes() == b"\x89PNG the old plot"
    assert os.listdir(tmp_path) == ["p.png"]


# ----------------------------------------------------------------------------------------------
# jaxdem fit


@pytest.fixture
def curve(tmp_path):
    def write(name: str, data: bytes | str) -> str:
        path = tmp_path / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
        return str(path)

    return write


def test_fit_refuses_what_it_cannot_fit_before_fitting(curve, capsys, no_work):
    """Issue 31 case 7 (the law's own parameters: docs/model.md) and case 11 (the file)."""
    data = curve("d.csv", "v0,e\n1,0.5\n2,0.4\n3,0.3\n")
    fit = ["fit", data, "--model", "elastic"]
    _refused(capsys, [*fit, "--fit", "surface_energy"], "surface_energy", "elastic law does not")
    _refused(capsys, ["fit", data, "--model", "jkr", "--fit", "adhesion_force"], "jkr law")
    _refused(capsys, [*fit, "--fit", "alpha_d,alpha_d"], "alpha_d twice")
    _refused(capsys, [*fit, "--fit", "colour"], "unknown parameter", "colour")
    _refused(capsys, [*fit, "--alpha-d", "0"], "starting value is 0", "--alpha-d")
    dup = curve("dup.csv", "v0,e,e\n1,0.5,0.9\n2,0.4,0.8\n3,0.3,0.7\n")
    _refused(capsys, ["fit", dup], "dup.csv: line 1", "'e' appears twice")
    ragged = curve("ragged.csv", "v0,e\n1,0.5\n2,0.4\n3,0.3,7\n4,0.2\n")
    _refused(capsys, ["fit", ragged], "ragged.csv: line 4", "3 values for the 2 columns")
    short = curve("short.csv", "v0,e,sigma\n1,0.5,0.1\n2,0.4\n3,0.3,0.1\n")
    _refused(capsys, ["fit", short], "short.csv: line 3", "2 values for the 3 columns")
    latin = curve("latin.csv", "v0,e,note\n1,0.5,caf\xe9\n".encode("latin-1"))
    _refused(capsys, ["fit", latin], "latin.csv", "not UTF-8")
    folder = os.path.dirname(data)
    _refused(capsys, ["fit", folder], "is a folder")


def test_fit_reads_a_byte_order_mark():
    """Excel's "CSV UTF-8" starts with a byte-order mark: the header is still v0,e."""
    import tempfile

    from jaxdem.cli._fit import read_curve

    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "excel.csv")
        with open(path, "wb") as f:
            f.write("\ufeffv0,e,sigma\r\n1,0.5,0.01\r\n2,0.4,0.02\r\n\r\n".encode())
        assert read_curve(path) == ([1.0, 2.0], [0.5, 0.4], [0.01, 0.02])


def test_fit_refuses_data_that_cannot_determine_it(curve, capsys, monkeypatch):
    """Every impact sticks at the starting values (the elastic law sticks below v_cs: 1 mm/s is
    far below), or e does not depend on a parameter the law reads (without the jump-in force,
    its range changes nothing), or the law does not read it (the elastic law never yields):
    refused before the fit, which is never called."""
    import jaxdem
    import jaxdem.studies._curve_fit

    def forbidden(*args, **kwargs):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(jaxdem.studies._curve_fit, "fit_restitution_curve", forbidden)
    slow = curve("slow.csv", "v0,e\n0.001,0.5\n0.0015,0.4\n0.002,0.3\n")
    v_cs = float(jaxdem.sticking_velocity_estimate(jaxdem.limestone()))
    assert v_cs > 0.01  # the energy estimate of v_cs (docs/model.md §5): all of slow.csv sticks
    _refused(capsys, ["fit", slow, "--model", "elastic"], "slow.csv", "no impact", "detaches")
    fast = curve("fast.csv", "v0,e\n1,0.5\n1.5,0.4\n2,0.3\n")
    argv = ["fit", fast, "--model", "elastic", "--adhesion-force", "0", "--fit", "separation"]
    _refused(capsys, argv, "fast.csv", "does not change with separation")
    argv = ["fit", fast, "--model", "elastic", "--fit", "yield_strength"]
    _refused(capsys, argv, "--fit yield_strength", "does not read it", "it reads alpha_d")


def test_fit_progress_line(capsys):
    """Large files show how long the fit has run (a tqdm line on stderr)."""
    import time

    from jaxdem.cli._fit import _elapsed

    with _elapsed("jaxdem fit: 10000 points", True):
        time.sleep(1.2)
    err = capsys.readouterr().err
    assert "jaxdem fit: 10000 points: fitting, 00:01 elapsed" in err
    with _elapsed("quiet", False):
        pass
    assert capsys.readouterr().err == ""


# ----------------------------------------------------------------------------------------------
# Material files and unit strings


BAD_MATERIALS = {
    # file name, content, what the message names
    "huge.toml": (f'base = "limestone"\n[parameters]\nr_eff = 1{"0" * 400}\n', "r_eff"),
    "sources.toml": ('base = "limestone"\nsources = "x"\n', "sources"),
    "bare_unit.toml": ('base = "limestone"\n[parameters]\nr_eff = "m"\n', "r_eff"),
    "speed_unit.toml": ('base = "limestone"\n[target]\nyoungs_modulus = "GPa"\n', "youngs_modulus"),
    "latin.toml": ('base = "limestone"\nname = "caf\xe9"\n'.encode("latin-1"), "not UTF-8"),
    "negative.toml": ('base = "limestone"\n[parameters]\nr_eff = -1\n', "r_eff"),
    "base.toml": ('base = "granite"\n', "base"),
    "name.toml": ('base = "limestone"\nname = 3\n', "name"),
    "not_toml.toml": ("r_eff = = 1\n", "not valid TOML"),
}


def test_bad_material_files_name_the_file_and_the_key(tmp_path, capsys, no_work):
    before = {}
    for name, (text, _) in BAD_MATERIALS.items():
        (tmp_path / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    (tmp_path / "x.toml").mkdir()
    before = _snapshot(tmp_path)
    for name, (_, key) in BAD_MATERIALS.items():
        path = str(tmp_path / name)
        _refused(capsys, ["impact", "--v0", "1", "--material", path], path, key)
    path = str(tmp_path / "x.toml")
    _refused(capsys, ["impact", "--v0", "1", "--material", path], path, "is a folder")
    assert _snapshot(tmp_path) == before


def test_a_unit_without_a_number_is_refused(capsys, no_work):
    from jaxdem.io._units import to_si

    for argv in (["--v0", "m/s"], ["--v0", "1", "--r-eff", "um"]):
        with pytest.raises(SystemExit) as exit_:
            main(["impact", "--model", "elastic", *argv])
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert "has no number" in err and repr(argv[-1]) in err
    with pytest.raises(SystemExit):
        main(["sweep", "--v0-range", "mm/s:1 m/s:3", "--out", "x.csv"])
    assert "'mm/s' has no number" in capsys.readouterr().err
    # A number with its unit is still the SI value (1 mm/s), and plain numbers are SI.
    assert to_si("1 mm/s", "m/s") == pytest.approx(1e-3, rel=1e-15)
    assert to_si(".5e-3", "m/s") == 5e-4
    with pytest.raises(ValueError, match="not a finite number"):
        to_si("1e400", "m/s")
    assert np.isfinite(to_si("-2 um", "m"))


def test_an_angular_velocity_needs_its_angle(capsys, no_work):
    """pint counts a radian as 1, so `10 Hz` would pass for 10 rad/s where 10 turns a second
    are 2*pi*10 rad/s: a frequency is refused for a spin, a unit with its angle is converted."""
    from jaxdem.io._units import to_si

    with pytest.raises(SystemExit) as exit_:
        main(["impact", "--v0", "1", "--angle", "30", "--omega0", "10 Hz"])
    assert exit_.value.code == 2
    assert "'10 Hz' has no angle unit" in capsys.readouterr().err
    assert to_si("600 rpm", "rad/s") == pytest.approx(20 * np.pi, rel=1e-15)
    assert to_si("360 deg/s", "rad/s") == pytest.approx(2 * np.pi, rel=1e-15)
    assert to_si("1 rad", "deg") == pytest.approx(180 / np.pi, rel=1e-15)
    with pytest.raises(ValueError, match="has an angle unit"):
        to_si("30 deg", "-")


#: Flags that would change nothing on the path they are given to, or that another flag
#: overrides: refused before any work, naming the flag, where they were silently ignored.
IGNORED = [
    # --restitution sets alpha_d from the Hertz-Tsuji inverse, checked on one adhesion
    (["sweep", "--model", "elastic", "--adhesion-force", "0", "--v0", "0.5",
      "--restitution", "0.5", "--alpha-d-range", "0.1,0.2"], "--alpha-d-range"),
    (["sweep", "--model", "elastic", "--v0", "0.5", "--restitution", "0.5",
      "--adhesion-force-range=-2e-9,0"], "--adhesion-force-range"),
    # the diffrax reference is adaptive: no Gear steps
    (["impact", "--v0", "0.5", "--solver", "diffrax", "--steps-per-contact", "50"],
     "--steps-per-contact"),
    # Tomas' options do nothing without yield
    (["impact", "--v0", "0.5", "--model", "elastic", "--yield-law", "printed"], "--yield-law"),
    (["impact", "--v0", "0.5", "--model", "elastic", "--damping-overlap", "total"],
     "--damping-overlap"),
    # F_h0 scaled with the radius, for a law that does not read F_h0
    (["sweep", "--model", "jkr", "--v0", "0.5", "--r-eff-range", "1e-7,1e-6",
      "--adhesion-scaling", "proportional"], "--adhesion-scaling"),
    (["vcs", "--model", "dmt", "--r-eff-range", "1e-7,1e-6", "--adhesion-scaling",
      "proportional"], "--adhesion-scaling"),
    # a material parameter the law does not read (`ContactModel.reads`)
    (["impact", "--v0", "0.5", "--model", "jkr", "--kappa-p", "0.1"], "--kappa-p"),
    (["impact", "--v0", "0.5", "--model", "dmt", "--separation", "4e-10"], "--separation"),
    (["impact", "--v0", "0.5", "--surface-energy", "0.1"], "--surface-energy"),
    (["sweep", "--model", "thornton-ning", "--v0", "0.5", "--adhesion-force-range=-2e-9,0"],
     "--adhesion-force-range"),
    (["impact", "--v0", "0.5", "--angle", "30", "--friction", "0.3", "--yield-strength", "1e8"],
     "--yield-strength"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "named"), IGNORED)
def test_flags_that_would_be_ignored_are_refused(tmp_path, capsys, no_work, argv, named):
    out = ["--out", str(tmp_path / "t.csv")] if argv[0] in ("sweep", "vcs") else []
    _refused(capsys, [*argv, *out], named)
