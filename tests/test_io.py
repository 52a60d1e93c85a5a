"""For the people who use it: labelled datasets, materials as files, units, fitting from a file.

- A sweep written as NetCDF and reopened with plain xarray has the swept inputs as dimensions,
  and its labels are right: without adhesion the restitution at `alpha_d = a` is the exact
  Hertz–Tsuji value e(a) (Antypov & Elliott), whatever the velocity.
- Material files: the shipped presets are files; a file with units and a base preset gives the
  same parameters as the flags; bad files are refused naming the file and the key.
- Units on the command line: `--v0 "2 m/min"` is the same impact as `--v0 0.0333...`.
- `jaxdem fit`: recovers known parameters from synthetic noisy data, its 1-sigma errors cover
  the truth (3 sigma), and bad files are refused naming the row and the column.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

import jaxdem
from jaxdem.cli._main import main


def test_sweep_netcdf_and_zarr_are_one_labelled_dataset(tmp_path, capsys, monkeypatch):
    from jaxdem.io._datasets import ZarrGrid, write_zarr

    argv = ["sweep", "--model", "elastic", "--adhesion-force", "0", "--no-progress"]
    argv += ["--v0-range", "0.1:3:3", "--alpha-d-range", "0.5,0.1", "--chunk-size", "4"]
    nc, store = tmp_path / "sweep.nc", tmp_path / "sweep.zarr"
    assert main([*argv, "--out", str(nc)]) == 0
    capsys.readouterr()
    ds = xr.open_dataset(nc)
    assert ds.restitution.dims == ("v0", "alpha_d")  # in the order of the grid's axes
    np.testing.assert_allclose(ds.v0, np.geomspace(0.1, 3, 3), rtol=1e-12)
    np.testing.assert_array_equal(ds.alpha_d, [0.1, 0.5])  # coordinates sorted
    for a in (0.1, 0.5):
        exact = float(jaxdem.restitution_from_damping(a))
        np.testing.assert_allclose(ds.restitution.sel(alpha_d=a), exact, rtol=1e-8)
    assert ds.max_overlap.attrs["units"] == "m" and ds.v0.attrs["units"] == "m/s"
    assert ds.attrs["model"] == "elastic" and ds.attrs["youngs_modulus"] == 70e9
    assert ds.stuck.dtype == bool and not bool(ds.stuck.any())
    assert ds.status.attrs["flag_meanings"].split() == ["undecided", "detached", "stuck"]
    # The overlap grows with the speed as Hertz says: h_max ~ v0^{4/5} at fixed alpha_d.
    h = ds.max_overlap.sel(alpha_d=0.1).values
    slope = np.diff(np.log(h)) / np.diff(np.log(ds.v0.values))
    np.testing.assert_allclose(slope, 0.8, rtol=1e-3)

    # Zarr, chunk by chunk (blocks of 2 v0 x 2 alpha_d: the last one partial). Killed in the
    # middle of its second block (one variable written, then the process dies) ...
    save, calls = ZarrGrid.save, []

    class Killed(Exception):
        pass

    def interrupted(self, c, part):
        calls.append(c)
        if len(calls) == 2:
            self.group["restitution"][self.slices[c]] = 0.0
            raise Killed
        save(self, c, part)

    def killed_run(*extra):
        calls.clear()
        monkeypatch.setattr(ZarrGrid, "save", interrupted)
        with pytest.raises(Killed):
            main([*argv, "--out", str(store), *extra])
        monkeypatch.setattr(ZarrGrid, "save", save)
        capsys.readouterr()

    killed_run()
    partial = tmp_path / "sweep.zarr.partial"
    assert len(list(partial.glob("chunk_*"))) == 1
    # Another run's blocks are never mixed in: other inputs into the same store are refused.
    other = [a.replace("0.1:3:3", "0.2:3:3") for a in argv]
    assert main([*other, "--out", str(store)]) == 2
    assert "different run" in capsys.readouterr().err
    # ... the same command resumes (the path however spelt): only the unmarked block is run.
    assert main([*argv, "--out", f"{store}/"]) == 0
    assert "resuming sweep" in capsys.readouterr().err and not partial.exists()
    xr.testing.assert_identical(xr.open_zarr(store).load(), ds.load())
    # The finished store is an output: run again, it is replaced only with --overwrite.
    assert main([*argv, "--out", str(store)]) == 2
    assert "exists; give --overwrite" in capsys.readouterr().err
    # A store replaced while its markers survive is not trusted: it is a finished output again,
    # replaced only with --overwrite, and then the run starts afresh.
    killed_run("--overwrite")
    with pytest.raises(ValueError, match="exists"):
        write_zarr(xr.open_dataset(nc), str(store))
    write_zarr(xr.open_dataset(nc), str(store), overwrite=True)
    assert main([*argv, "--out", str(store)]) == 2
    assert "exists (a Zarr store jaxdem wrote); give --overwrite" in capsys.readouterr().err
    assert main([*argv, "--out", str(store), "--overwrite"]) == 0
    assert "resuming" not in capsys.readouterr().err
    xr.testing.assert_identical(xr.open_zarr(store).load(), ds.load())
    # A Zarr store streams alone.
    assert main([*argv, "--out", str(store), "--out", str(nc)]) == 2
    assert "takes no other --out" in capsys.readouterr().err


def test_vcs_netcdf_and_zarr(tmp_path, capsys):
    argv = ["vcs", "--model", "jkr", "--material", "ammonium-fluorescein-silicon", "--json"]
    argv += ["--alpha-d-range", "0.0,0.1", "--no-progress", "--out"]
    assert main([*argv, str(tmp_path / "vcs.nc")]) == 0
    result = json.loads(capsys.readouterr().out)
    ds = xr.open_dataset(tmp_path / "vcs.nc")
    assert ds.v_cs.dims == ("alpha_d",) and ds.v_cs.attrs["units"] == "m/s"
    np.testing.assert_allclose(ds.v_cs.values, result["v_cs"], rtol=1e-12)
    assert list(ds.status.values) == ["ok", "ok"]
    assert np.all(np.diff(ds.v_cs.values) > 0)  # damping raises the sticking velocity
    assert main([*argv, str(tmp_path / "vcs.zarr")]) == 0
    capsys.readouterr()
    xr.testing.assert_identical(xr.open_zarr(tmp_path / "vcs.zarr").load(), ds.load())


def test_material_files(tmp_path, capsys):
    # The presets are files shipped in the package, listed with their sources.
    assert main(["materials", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert set(listed) == set(jaxdem.preset_names()) >= {"limestone", "psl-quartz"}
    assert "Pasha" in listed["ammonium-fluorescein-silicon"]["source"]
    # A file with units and a base preset.
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nbase = "limestone"\n[parameters]\nr_eff = "0.5 um"\n'
        'youngs_modulus = "10 GPa"\n[target]\nyoungs_modulus = "182 GPa"\n'
        '[sources]\nr_eff = "measured"\n'
    )
    p = jaxdem.load_material(path)
    flags = jaxdem.limestone(r_eff=0.5e-6, youngs_modulus=10e9, target_youngs_modulus=182e9)
    for name in jaxdem.Params._fields:
        assert float(getattr(p, name)) == pytest.approx(float(getattr(flags, name)), rel=1e-12)
    assert jaxdem.read_material(path).sources["r_eff"] == "measured"
    # Flags override a file; the CLI reads it.
    assert main(["impact", "--material", str(path), "--v0", "1", "--alpha-d", "0.3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["params"]["r_eff"] == pytest.approx(0.5e-6) and result["params"]["alpha_d"] == 0.3
    bad = {
        "unknown field(s) ['colour']": "[parameters]\ncolour = 3\n",
        "misses": "[parameters]\nr_eff = 1e-6\n",
        "wrong dimension": 'base = "limestone"\n[parameters]\nr_eff = "3 kg"\n',
        "must be a number": 'base = "limestone"\n[parameters]\nr_eff = true\n',
        "not valid TOML": "[parameters\n",
        "r_eff must be > 0": 'base = "limestone"\n[parameters]\nr_eff = -1.0\n',
    }
    for message, text in bad.items():
        path.write_text(text)
        assert main(["impact", "--material", str(path), "--v0", "1"]) == 2, message
        err = capsys.readouterr().err
        assert message in err and (str(path) in err or "r_eff" in err), err


def test_units_on_the_command_line(capsys):
    assert main(["impact", "--v0", "2 m/min", "--r-eff", "0.3 um", "--json"]) == 0
    with_units = json.loads(capsys.readouterr().out)
    assert main(["impact", "--v0", repr(2 / 60), "--r-eff", "3e-7", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert with_units["v0"] == pytest.approx(2 / 60, rel=1e-15)
    assert with_units["restitution"] == pytest.approx(plain["restitution"], rel=1e-12)
    with pytest.raises(SystemExit) as exit_:  # argparse refuses it: one line, status 2
        main(["impact", "--v0", "2 kg"])
    assert exit_.value.code == 2
    assert "argument --v0: '2 kg' has the wrong dimension" in capsys.readouterr().err


@pytest.fixture(scope="module")
def curve(tmp_path_factory):
    """Synthetic data: the elastic-plastic limestone at alpha_d = 0.3 (F_h0 = -2.64 nN, p_f =
    300 MPa) on the velocities of tests/test_calibrate.py's curve, with 1 % noise: the fit is
    the same compiled program as the library's fits there (this test runs on their worker,
    tests/conftest.py)."""
    truth = {"alpha_d": 0.3, "adhesion_force": -2.64e-9, "yield_strength": 300e6}
    v0 = np.geomspace(0.06, 5.0, 10)
    e = np.asarray(jaxdem.impact(jaxdem.limestone(**truth), v0, "elastic-plastic").restitution)
    sigma = 0.01 * e
    data = e + sigma * np.random.default_rng(7).standard_normal(e.size)
    path = tmp_path_factory.mktemp("fit") / "curve.csv"
    rows = "\n".join(f"{v:.17g},{x:.17g},{s:.17g}" for v, x, s in zip(v0, data, sigma, strict=True))
    path.write_text("v0,e,sigma\n" + rows + "\n")
    return path, truth


@pytest.mark.filterwarnings("error::RuntimeWarning")  # e.g. numpy's on the band's draws
def test_fit_recovers_known_parameters(curve, tmp_path, capsys):
    from jaxdem.studies._calibrate import CALIBRATION_STEPS

    path, truth = curve
    png = tmp_path / "fit.png"
    argv = ["fit", str(path), "--fit", "alpha_d,adhesion_force,yield_strength"]
    argv += ["--alpha-d", "0.2", "--adhesion-force", "-2e-9", "--yield-strength", "400e6"]
    assert main([*argv, "--json", "--plot", str(png)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["converged"]
    # The command fits at the library's step count for fits, not at the impact default.
    assert result["steps_per_contact"] == CALIBRATION_STEPS
    # ... and reports the model's options and the start it fitted from.
    assert result["model"] == "elastic-plastic" and result["yield_law"] == "continuous"
    assert result["params"]["yield_strength"] == 400e6 and result["params"]["alpha_d"] == 0.2
    for name, value in truth.items():
        fitted = result["parameters"][name]
        assert abs(fitted["value"] - value) < 3 * fitted["std"], (name, fitted, value)
        assert fitted["std"] < 0.2 * abs(value)
    corr = np.asarray(result["correlation"])
    np.testing.assert_allclose(np.diag(corr), 1.0, rtol=1e-12)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 1)
    # The residuals are the noise: their normalised scatter is about one.
    chi = np.asarray(result["residuals"]) / (0.01 * np.asarray(result["e"]))
    assert 0.3 < np.sqrt(np.mean(chi**2)) < 2.0
    assert png.stat().st_size > 10_000


def test_fit_refuses_bad_files(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    cases = {
        "missing column 'e'": "v0,restitution\n1,0.5\n",
        "row 2, column 'v0': 'fast' is not a number": "v0,e\n1,0.5\nfast,0.4\n",
        "row 1, column 'e': 1.2 is outside (0, 1)": "v0,e\n1,1.2\n2,0.5\n",
        "row 2, column 'v0': -1 m/s must be > 0": "v0,e\n1,0.5\n-1,0.4\n",
        "2 points for 2 parameters": "v0,e\n1,0.5\n2,0.4\n",
        "row 1, column 'sigma': 0 must be > 0": "v0,e,sigma\n1,0.5,0\n2,0.4,0.1\n3,0.3,0.1\n",
    }
    for message, text in cases.items():
        path.write_text(text)
        code = main(["fit", str(path), "--fit", "alpha_d,adhesion_force"])
        assert code == 2, message
        assert message in capsys.readouterr().err, message
    assert main(["fit", str(path), "--fit", "colour"]) == 2
    assert "unknown parameter" in capsys.readouterr().err
