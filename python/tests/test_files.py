"""Result and packing files: `read_result` against h5py (every dataset bitwise, its units,
long name and dimension scale, every root attribute), `read_packing` against h5py and
`jamrheo inspect`, and `write_packing` round trips that `jamrheo inspect` reads the same."""

import h5py
import numpy as np
import pytest

import jamrheo


def same_bits(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def text(v):
    return v.decode() if isinstance(v, bytes) else v


def files(db, protocol):
    jobs = db.jobs("outputs", protocol=protocol)
    paths = jobs[jobs.state == "succeeded"].result_file.tolist()
    assert paths, protocol
    return paths


@pytest.mark.parametrize("protocol", ["prepare", "aqs", "step", "modes"])
def test_read_result_is_what_h5py_reads(db, protocol):
    for path in files(db, protocol):
        ds = jamrheo.read_result(path)
        with h5py.File(path, "r") as f:
            attrs = {k: text(v) for k, v in f.attrs.items() if k != "format_version"}
            assert set(ds.attrs) == set(attrs)
            for k, v in attrs.items():
                got = ds.attrs[k]
                if isinstance(v, str):
                    assert got == v, k
                elif np.issubdtype(np.asarray(v).dtype, np.integer):
                    assert isinstance(got, int) and got == int(v), k
                else:
                    assert isinstance(got, float) and same_bits(got, v), k
            names = list(f["series"])
            assert names
            for name in names:
                h = f["series"][name]
                v = ds[name]
                assert same_bits(v.values, h[()]), name
                assert v.attrs["units"] == text(h.attrs["units"]), name
                assert v.attrs["long_name"] == text(h.attrs["long_name"]), name
                # an abscissa is a dimension scale (its own dimension); a series names its
                # abscissa as its scale; a list has neither
                scales = [s.name.rsplit("/", 1)[-1] for s in h.dims[0].values()]
                dim = name if h.is_scale else scales[0] if scales else f"{name}_index"
                assert v.dims == (dim,), name
                assert (name in ds.coords) == h.is_scale, name
            for name, g in f["configurations"].items():
                assert same_bits(ds[f"{name}_positions"].values, g["positions"][()])
                assert same_bits(ds[f"{name}_diameters"].values, g["diameters"][()])
                assert same_bits(ds[f"{name}_box_length"].values, g.attrs["box_length"])
                assert same_bits(ds[f"{name}_shear_strain"].values, g.attrs["shear_strain"])
                for part in ("positions", "diameters"):
                    for a in ("units", "long_name"):
                        assert ds[f"{name}_{part}"].attrs[a] == text(g[part].attrs[a])


def test_read_result_refuses_what_is_not_a_result_file(cli, tmp_path):
    with pytest.raises(jamrheo.Error) as e:
        jamrheo.read_result(tmp_path / "none.h5")
    assert str(e.value) == f"result file {tmp_path / 'none.h5'}: no such file"


def test_read_packing_is_what_h5py_and_inspect_read(db, cli):
    for path in files(db, "packing"):
        p = jamrheo.read_packing(path)
        with h5py.File(path, "r") as f:
            assert same_bits(p.positions, f["positions"][()])
            assert same_bits(p.diameters, f["diameters"][()])
            for k in ("box_length", "shear_strain", "alpha", "epsilon", "phi_j", "dphi"):
                assert same_bits(getattr(p, k), f.attrs[k]), k
            assert p.seed == int(f.attrs["seed"])
            assert p.parameters["job_key"] == text(f.attrs["job_key"])
            # the observables as written (the reader takes n, box_length and shear_strain
            # from the configuration)
            for k, v in p.observables.items():
                if k not in ("n", "box_length", "shear_strain"):
                    assert same_bits(v, f.attrs[k]), k
        # recomputed, as `jamrheo inspect` recomputes them
        assert jamrheo.observables(p) == cli.json("inspect", path)


def test_write_packing_round_trips(db, cli, tmp_path):
    path = files(db, "packing")[0]
    p = jamrheo.read_packing(path)
    out = tmp_path / "copy.h5"
    jamrheo.write_packing(out, p)
    assert cli.json("inspect", out) == cli.json("inspect", path)
    back = jamrheo.read_packing(out)
    for k in ("positions", "diameters", "box_length", "shear_strain", "alpha", "epsilon", "phi_j", "dphi"):
        assert same_bits(getattr(back, k), getattr(p, k)), k
    assert (back.seed, back.observables, back.parameters) == (p.seed, p.observables, p.parameters)
    # a packing made from numpy arrays alone
    fresh = jamrheo.Packing(
        positions=p.positions, diameters=p.diameters, box_length=p.box_length, shear_strain=p.shear_strain
    )
    jamrheo.write_packing(tmp_path / "fresh.h5", fresh)
    assert cli.json("inspect", tmp_path / "fresh.h5") == cli.json("inspect", path)
    # refused as the reader would refuse it, with the file named
    bad = jamrheo.Packing(positions=p.positions, diameters=p.diameters, box_length=0.5)
    with pytest.raises(jamrheo.Error, match=r"^packing file .*bad\.h5: attribute 'box_length' = 0\.5 is too small"):
        jamrheo.write_packing(tmp_path / "bad.h5", bad)
    assert not (tmp_path / "bad.h5").exists()
    with pytest.raises(jamrheo.Error) as e:
        jamrheo.read_packing(tmp_path / "none.h5")
    assert str(e.value) == cli.error("inspect", tmp_path / "none.h5")
