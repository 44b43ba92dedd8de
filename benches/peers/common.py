"""Helpers of the LAMMPS and jax-md comparison scripts: the benchmark start as text, an
independent brute-force numpy evaluator (energy, forces, pressure, stress) that checks every
tool's final state, a probe of the foreign load during a run, and the JSON results.

The start and its FIRE minimum are written by jamrheo (`cargo run --release --example
bench_start -- $PEERS_OUT`, done by benches/peers.sh): N = 1156 discs, 50:50 bidisperse
(D = 1.0, 1.4), periodic square box at phi = 0.86.

Potential: U = (eps/2) (1 - r/D_jk)^2 for r < D_jk, D_jk = (D_j + D_k)/2, eps = 1 (the paper's
harmonic contacts). Box [[L, xy], [0, L]] (columns are lattice vectors: Lees-Edwards under a
tilt xy = gamma L). Stress s_ab = (1/A) sum_{j<k} r_jk,a F_jk,b (LAMMPS' pressure-tensor sign:
pxy = -sigma_xy of jamrheo, where sigma = L^-2 dU/dgamma > 0 for a solid under positive strain).
"""
import json
import os
import statistics
import tempfile
import time

import numpy as np

# Everything a run writes goes to PEERS_OUT (default: a folder in the system temp dir).
OUT = os.environ.get("PEERS_OUT", os.path.join(tempfile.gettempdir(), "jamrheo-peers"))
RESULTS = os.path.join(OUT, "results")
WORK = os.path.join(OUT, "work")


def load_packing(name="start"):
    """OUT/NAME.txt as a dict: N, L, phi, seed, pos (N, 2), diam (N,), species (N,)."""
    path = os.path.join(OUT, name + ".txt")
    if not os.path.exists(path):
        raise SystemExit(f"{path} missing: run `cargo run --release --example bench_start -- {OUT}`")
    with open(path) as f:
        f.readline()
        n, length, phi, seed = f.readline()[1:].split()
    a = np.loadtxt(path, comments="#")
    cfg = dict(N=int(n), L=float(length), phi=float(phi), seed=int(seed),
               pos=a[:, 0:2].copy(), diam=a[:, 2].copy(), species=a[:, 3].astype(np.int64))
    if len(cfg["pos"]) != cfg["N"]:
        raise SystemExit(f"{path}: {len(cfg['pos'])} discs, header says {cfg['N']}")
    return cfg


def evaluate(pos, diam, L, xy=0.0, eps=1.0):
    """Energy per disc, pressure, stress and force norms by brute force over all pairs."""
    pos = np.asarray(pos, dtype=np.float64)
    diam = np.asarray(diam, dtype=np.float64)
    n = len(pos)
    box = np.array([[L, xy], [0.0, L]])
    s = pos @ np.linalg.inv(box).T  # fractional coordinates
    i, j = np.triu_indices(n, 1)
    ds = s[i] - s[j]
    ds -= np.round(ds)
    dr = ds @ box.T
    r = np.sqrt(np.sum(dr * dr, axis=1))
    D = 0.5 * (diam[i] + diam[j])
    m = r < D
    i, j, dr, r, D = i[m], j[m], dr[m], r[m], D[m]
    h = 1.0 - r / D
    fij = (eps / D * h / r)[:, None] * dr  # force on i from j (repulsive)
    F = np.zeros_like(pos)
    np.add.at(F, i, fij)
    np.add.at(F, j, -fij)
    sig = np.einsum("ka,kb->ab", dr, fij) / (L * L)
    fn = np.sqrt(np.sum(F * F, axis=1))
    return dict(e_per_particle=0.5 * eps * float(np.sum(h * h)) / n,
                pressure=0.5 * float(sig[0, 0] + sig[1, 1]), sxy=float(sig[0, 1]),
                max_f=float(fn.max()), mean_f=float(fn.mean()), n_contacts=int(m.sum()))


def stats(xs):
    xs = [float(x) for x in xs]
    return dict(median=statistics.median(xs), min=min(xs), max=max(xs), n=len(xs), all=xs)


def save_json(name, obj):
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, name)
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
    return path


# ---- foreign load: how many cores other processes kept busy during a run ----
_HZ = os.sysconf("SC_CLK_TCK")


def _busy_jiffies():
    with open("/proc/stat") as f:
        v = list(map(int, f.readline().split()[1:9]))
    return sum(v) - v[3] - v[4]  # all but idle and iowait


def _children_cpu():
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


class LoadProbe:
    """`with LoadProbe() as lp: run a child` → lp.wall, lp.own_cores, lp.foreign_cores."""

    def __enter__(self):
        self.t0, self.b0, self.c0 = time.perf_counter(), _busy_jiffies(), _children_cpu()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t0
        busy = (_busy_jiffies() - self.b0) / _HZ / self.wall
        self.own_cores = (_children_cpu() - self.c0) / self.wall
        self.foreign_cores = max(0.0, busy - self.own_cores)
        return False


def wait_quiet(threshold=0.3):
    """Waits (1 s samples) until other processes use < threshold cores, at most PEERS_MAX_WAIT
    seconds (default 0: don't wait). Returns the seconds waited."""
    cap = float(os.environ.get("PEERS_MAX_WAIT", "0"))
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < cap:
        b0, s0 = _busy_jiffies(), time.perf_counter()
        time.sleep(1.0)
        if (_busy_jiffies() - b0) / _HZ / (time.perf_counter() - s0) < threshold:
            break
    return time.perf_counter() - t0
