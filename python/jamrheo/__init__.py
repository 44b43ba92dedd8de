"""jamrheo from Python: the job store's tables as pandas data frames, result files as xarray
datasets, packings as numpy arrays, and the physics kernel for interactive use.

The Rust library does the work (the native module ``jamrheo._native``, built with PyO3); this
module only turns its results into Python objects. Every call that reads the store or a file,
or computes, releases the GIL. Failures raise :class:`Error` with the one-line message the
command line prints after ``error:``.

    import jamrheo
    db = jamrheo.open("campaign.db")
    moduli = db.moduli("readme", protocol="step", dphi=1e-3)
    ds = jamrheo.read_result(db.jobs("readme", protocol="step").result_file[0])
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Dict, Optional

import numpy as np

from . import _native
from ._native import Error

__all__ = [
    "Error",
    "Database",
    "Packing",
    "open",
    "read_result",
    "read_packing",
    "write_packing",
    "energy",
    "forces",
    "stress",
    "observables",
    "minimize",
    "step",
    "aqs",
    "__version__",
    "KERNEL_VERSION",
    "GIT_COMMIT",
]

__version__, KERNEL_VERSION, GIT_COMMIT = _native.versions()


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------


def _frame(columns):
    """A DataFrame from the native ``[(name, values, kind)]``: float64 (NaN for none), int64,
    pandas' nullable Int64 where an integer column has gaps, text (None for none)."""
    import pandas as pd

    data = {}
    for name, values, kind in columns:
        if kind == "nullable_int":
            values = pd.array(values, dtype="Int64")
        elif kind == "text":
            values = pd.array(values, dtype=object)
        data[name] = values
    return pd.DataFrame(data, columns=[c[0] for c in columns])


def _where(where: Optional[str], **fields) -> Optional[str]:
    """The ``--where`` text of ``where`` and the keyword filters (numbers in round-trip form,
    so the store sees exactly the value given; a keyword overrides the same field of ``where``)."""
    parts = [where] if where else []
    for key, value in fields.items():
        if value is not None:
            parts.append(f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}")
    return ",".join(parts) if parts else None


class Database:
    """A job database (an SQLite file or a ``postgres://`` URL) and its data directory, opened
    read-only for every call, as the command line opens it. Make one with :func:`open`.

    Every table method takes the command line's selection: ``campaign``, ``protocol``
    (prepare, packing, aqs, oscillatory, step, modes), ``where`` (``"dphi=1e-4,omega=1e-2"``)
    and the same fields as keywords ``dphi``, ``omega``, ``gamma``, ``seed``.
    """

    def __init__(self, db: str, data: Optional[str] = None):
        self.db = os.fspath(db)
        self.data = os.fspath(data) if data is not None else None
        _native.check_store(self.db, self.data)

    def __repr__(self) -> str:
        return f"jamrheo.Database({self.db!r})" if "://" not in self.db else "jamrheo.Database(<postgres>)"

    def _query(self, what, campaign, protocol, where, dphi, omega, gamma, seed):
        f = _where(where, dphi=dphi, omega=omega, gamma=gamma, seed=seed)
        return _frame(_native.query_table(self.db, self.data, what, campaign, protocol, f))

    def moduli(self, campaign, protocol=None, where=None, *, dphi=None, omega=None, gamma=None, seed=None):
        """``jamrheo query moduli``: every scalar per grid point: n, mean, sd, se, expected,
        failed, not stationary."""
        return self._query("moduli", campaign, protocol, where, dphi, omega, gamma, seed)

    def curves(self, campaign, protocol=None, where=None, *, dphi=None, omega=None, gamma=None, seed=None):
        """``jamrheo query curves``: curves averaged pointwise over seeds, one row per point."""
        return self._query("curves", campaign, protocol, where, dphi, omega, gamma, seed)

    def fits(self, campaign, protocol=None, where=None, *, dphi=None, omega=None, gamma=None, seed=None):
        """``jamrheo query fits``: every fit (fitted over the whole campaign, kept at the
        selected points) with its window and uncertainties."""
        return self._query("fits", campaign, protocol, where, dphi, omega, gamma, seed)

    def export(self, campaign, per_seed: bool = False):
        """``jamrheo export``: the tidy long table of every scalar result, per seed (with job
        key and result file, relative to ``attrs["metadata"]["data_directory"]``) or mean, s.e.
        and n over seeds; the campaign's provenance in ``DataFrame.attrs["metadata"]``."""
        columns, metadata = _native.export_table(self.db, self.data, campaign, bool(per_seed))
        frame = _frame(columns)
        frame.attrs["metadata"] = metadata
        return frame

    def jobs(self, campaign, protocol=None, where=None, *, dphi=None, omega=None, gamma=None, seed=None):
        """The campaign's jobs matching the selection, in job order, in every state:
        protocol, seed, dphi, omega, gamma, state, and for succeeded jobs the result file
        under the data directory (what ``jamrheo find`` prints)."""
        f = _where(where, dphi=dphi, omega=omega, gamma=gamma, seed=seed)
        return _frame(_native.job_table(self.db, self.data, campaign, protocol, f))


def open(db, data=None) -> Database:  # noqa: A001 (as the built-in, for files of another kind)
    """Opens a job database: an SQLite file or a ``postgres://user@host[:port]/db`` URL (the
    password in ``PGPASSWORD`` or ``~/.pgpass``). ``data`` is the directory of result files
    (default: ``$JAMRHEO_DATA``, else ``<db stem>.data/`` beside an SQLite file; required with
    PostgreSQL for the calls that read result files)."""
    if data is None:
        data = os.environ.get("JAMRHEO_DATA")
    return Database(db, data)


# ---------------------------------------------------------------------------------------------
# Result files
# ---------------------------------------------------------------------------------------------


def _dataset(r) -> "Any":
    """The xarray Dataset of a native result (see :func:`read_result`)."""
    import xarray as xr

    coords: Dict[str, Any] = {}
    data_vars: Dict[str, Any] = {}
    for name, values, units, long_name, dim in r["series"]:
        attrs = {} if units is None else {"units": units, "long_name": long_name}
        variable = xr.Variable((dim,), values, attrs)
        (coords if dim == name else data_vars)[name] = variable
    configurations = r["configurations"]
    same_n = len({len(c[2]) for c in configurations}) <= 1
    if configurations:
        coords["xy"] = xr.Variable(("xy",), np.array(["x", "y"]), {"long_name": "Cartesian component"})
    units = r["configuration_units"]
    for name, positions, diameters, box_length, shear_strain in configurations:
        particle = "particle" if same_n else f"{name}_particle"
        data_vars[f"{name}_positions"] = xr.Variable(
            (particle, "xy"), positions, {"units": units, "long_name": r["positions_long_name"]}
        )
        data_vars[f"{name}_diameters"] = xr.Variable(
            (particle,), diameters, {"units": units, "long_name": r["diameters_long_name"]}
        )
        data_vars[f"{name}_box_length"] = xr.Variable((), box_length, {"units": units, "long_name": "box side L"})
        data_vars[f"{name}_shear_strain"] = xr.Variable(
            (), shear_strain, {"units": "1", "long_name": "accumulated Lees–Edwards shear strain γ"}
        )
    return xr.Dataset(data_vars, coords=coords, attrs=dict(r["attrs"]))


def read_result(path):
    """Reads a result file (docs/results-format.md) as an xarray Dataset.

    Each series is a variable on its abscissa's dimension (``time`` for a step's curves,
    ``strain`` for quasi-static shear, ``cycle`` for the oscillatory per-cycle series …),
    the abscissae being the coordinates; a list on no grid (bin edges, vector components) is
    on its own dimension ``<name>_index``. Every variable carries ``units`` and ``long_name``.
    Each configuration ``<name>`` is the variables ``<name>_positions`` [particle, xy],
    ``<name>_diameters`` [particle], ``<name>_box_length`` and ``<name>_shear_strain``
    (dimension ``<name>_particle`` instead when the configurations differ in N). The root
    attributes (``kind``, the protocol's scalars and parameters, the provenance) are
    ``Dataset.attrs``; counts are ``int``.
    """
    return _dataset(_native.read_result(os.fspath(path)))


# ---------------------------------------------------------------------------------------------
# Packings
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass
class Packing:
    """A packing: positions ``[N, 2]`` and diameters ``[N]`` (units ``D_S``), the Lees–Edwards
    box (side ``box_length``, strain ``shear_strain``), the potential (``alpha``, ``epsilon``),
    and what a packing file may hold besides (docs/packing-format.md): ``phi_j``, ``dphi``,
    ``seed``, the ``observables`` (a dict with the keys of ``jamrheo inspect --format json``)
    and free-form ``parameters`` (float or str)."""

    positions: np.ndarray
    diameters: np.ndarray
    box_length: float
    shear_strain: float = 0.0
    alpha: float = 2.0
    epsilon: float = 1.0
    phi_j: Optional[float] = None
    dphi: Optional[float] = None
    seed: Optional[int] = None
    observables: Optional[Dict[str, Any]] = None
    parameters: Dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64)
        self.diameters = np.ascontiguousarray(self.diameters, dtype=np.float64)
        if self.positions.ndim != 2 or self.diameters.ndim != 1:
            raise Error(
                f"packing: positions has shape {list(self.positions.shape)} and diameters "
                f"{list(self.diameters.shape)} (must be [N, 2] and [N])"
            )
        self.box_length = float(self.box_length)
        self.shear_strain = float(self.shear_strain)
        self.alpha = float(self.alpha)
        self.epsilon = float(self.epsilon)

    @property
    def n(self) -> int:
        """The number of particles N."""
        return len(self.diameters)


def _packing(d) -> Packing:
    return Packing(**d)


def read_packing(path) -> Packing:
    """Reads a packing file (any file satisfying docs/packing-format.md)."""
    return _packing(_native.read_packing(os.fspath(path)))


def write_packing(path, packing: Packing) -> None:
    """Writes a packing file, atomically; refused (nothing written) when a reader would refuse it."""
    _native.write_packing(os.fspath(path), packing)


# ---------------------------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------------------------


def energy(packing: Packing) -> float:
    """Total potential energy Σ U(r_jk) (units ε; per particle: divide by N)."""
    return _native.evaluate(packing)[0]


def forces(packing: Packing) -> np.ndarray:
    """The forces F_j = −∂U/∂r_j, ``[N, 2]`` (units ε/D_S)."""
    return _native.evaluate(packing)[3]


def stress(packing: Packing) -> Dict[str, float]:
    """The virial shear stress σ (eqn 5) and the pressure p (units ε/D_S²)."""
    _, shear_stress, pressure, _ = _native.evaluate(packing)
    return {"shear_stress": shear_stress, "pressure": pressure}


def observables(packing: Packing) -> Dict[str, Any]:
    """Every observable of a packing, as ``jamrheo inspect --format json`` prints it."""
    return _native.observables(packing)


def minimize(packing: Packing, *, shear_stabilize=False, tolerance=1e-14, max_iterations=20_000_000):
    """FIRE to mean |F| < tolerance, as ``jamrheo minimize``: returns the minimum (a new
    :class:`Packing` with its observables and the parameters the command writes) and the FIRE
    iterations. ``shear_stabilize`` treats the strain as a degree of freedom (Appendix A)."""
    d, iterations = _native.minimize(packing, bool(shear_stabilize), float(tolerance), int(max_iterations))
    return _packing(d), iterations


def step(packing: Packing, strain, *, t_max=None, dt=None, integrator=None, tolerance=None, out=None):
    """Step-strain relaxation of a packing, as ``jamrheo step`` (G(t), E(t), F(t), δr(t)):
    returns the result as :func:`read_result` reads it, and writes the result file to ``out``
    when given. ``integrator`` is ``"euler"`` (default) or ``"rkc"``."""
    out = os.fspath(out) if out is not None else None
    return _dataset(_native.step(packing, float(strain), t_max, dt, integrator, tolerance, out))


def aqs(packing: Packing, strain_max, *, out=None):
    """Quasi-static shear of a packing up to ``strain_max``, as ``jamrheo aqs`` (G_qs(γ)):
    returns the result as :func:`read_result` reads it (and writes it to ``out`` when given)."""
    out = os.fspath(out) if out is not None else None
    return _dataset(_native.aqs(packing, float(strain_max), out))
