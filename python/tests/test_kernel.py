"""The kernel from Python against the command line on the same packing: energy, forces and
stress against `jamrheo inspect`, `minimize` against `jamrheo minimize`, and one protocol run
(`step`, `aqs`) against the command, bitwise; the GIL is released while the kernel runs."""

import threading

import numpy as np
import pytest
import xarray as xr

import jamrheo
from test_files import files, same_bits


@pytest.fixture(scope="module")
def packing_file(db):
    return files(db, "packing")[0]


def test_energy_forces_and_stress_are_inspects(cli, packing_file):
    p = jamrheo.read_packing(packing_file)
    o = cli.json("inspect", packing_file)
    assert jamrheo.energy(p) / p.n == o["energy_per_particle"]
    assert jamrheo.stress(p) == {"shear_stress": o["shear_stress"], "pressure": o["pressure"]}
    f = jamrheo.forces(p)
    assert f.shape == (p.n, 2)
    norms = np.sqrt(f[:, 0] * f[:, 0] + f[:, 1] * f[:, 1])
    total = 0.0
    for x in norms.tolist():  # in the kernel's order
        total += x
    assert total / p.n == o["mean_force"]
    assert norms.max() == o["max_force"]
    # Newton's third law: the forces sum to zero
    assert np.abs(f.sum(axis=0)).max() < 1e-12


def test_a_bad_packing_is_refused(packing_file):
    p = jamrheo.read_packing(packing_file)
    p.diameters = p.diameters[:-1]
    with pytest.raises(jamrheo.Error, match="N mismatch"):
        jamrheo.energy(p)


def perturbed(packing_file, tmp_path):
    """The packing with its particles displaced a little, as a file and as read back."""
    p = jamrheo.read_packing(packing_file)
    rng = np.random.default_rng(7)
    q = jamrheo.Packing(
        positions=p.positions + 1e-3 * rng.standard_normal(p.positions.shape),
        diameters=p.diameters,
        box_length=p.box_length,
        shear_strain=p.shear_strain,
    )
    path = tmp_path / "perturbed.h5"
    jamrheo.write_packing(path, q)
    return path, jamrheo.read_packing(path)


@pytest.mark.parametrize("shear_stabilize", [False, True])
def test_minimize_is_the_commands(cli, packing_file, tmp_path, shear_stabilize):
    path, q = perturbed(packing_file, tmp_path)
    flags = ["--shear-stabilize"] if shear_stabilize else []
    out = tmp_path / "minimum.h5"
    summary = cli.json("minimize", path, "-o", out, "--tolerance", "1e-12", *flags)
    m, iterations = jamrheo.minimize(q, shear_stabilize=shear_stabilize, tolerance=1e-12)
    assert iterations == summary["iterations"] > 0
    written = jamrheo.read_packing(out)
    assert same_bits(m.positions, written.positions)
    assert same_bits(m.shear_strain, written.shear_strain)
    assert m.observables == written.observables
    assert m.parameters == written.parameters
    assert {k: summary[k] for k in m.observables} == m.observables


def test_step_is_the_commands(cli, packing_file, tmp_path):
    p = jamrheo.read_packing(packing_file)
    out = tmp_path / "step.h5"
    cli.json("step", packing_file, "--strain", "1e-3", "--t-max", "30", "-o", out)
    ds = jamrheo.step(p, 1e-3, t_max=30.0, out=tmp_path / "py.h5")
    xr.testing.assert_identical(ds, jamrheo.read_result(out))
    xr.testing.assert_identical(jamrheo.read_result(tmp_path / "py.h5"), jamrheo.read_result(out))
    assert ds.g_t.dims == ("time",) and ds.g_t.attrs["units"] == "ε/D_S²"
    for v in ("g_t", "energy_t", "relaxed_positions"):
        assert same_bits(ds[v].values, jamrheo.read_result(out)[v].values), v
    with pytest.raises(jamrheo.Error, match="integrator"):
        jamrheo.step(p, 1e-3, t_max=30.0, integrator="leapfrog")


def test_aqs_is_the_commands(cli, packing_file, tmp_path):
    p = jamrheo.read_packing(packing_file)
    out = tmp_path / "aqs.h5"
    cli.json("aqs", packing_file, "--strain-max", "1e-3", "-o", out)
    ds = jamrheo.aqs(p, 1e-3)
    xr.testing.assert_identical(ds, jamrheo.read_result(out))
    assert ds.g_qs.dims == ("strain",)


def test_the_kernel_releases_the_gil(packing_file):
    p = jamrheo.read_packing(packing_file)
    done = threading.Event()

    def run():
        jamrheo.step(p, 1e-3, t_max=300.0)
        done.set()

    t = threading.Thread(target=run)
    t.start()
    spins = 0
    while not done.is_set():
        spins += 1
    t.join()
    # with the GIL held for the whole run this thread would barely have run
    assert spins > 10_000
