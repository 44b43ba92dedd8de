#!/usr/bin/env python3
"""LAMMPS on the benchmark workload (PyPI wheel: pip install "lammps[mpi]"; without the extra
the wheel cannot load libmpi).

  python3 benches/peers/lammps.py                       # FIRE at 1e-12 and 1e-14, then shear
  python3 benches/peers/lammps.py --runs 3 --only fire --ftol 1e-14

FIRE (fire.lmp): from OUT/start.txt to max per-atom |F| < FTOL.
Overdamped shear (overdamped.lmp): STEPS steps of overdamped Euler (dt = 0.01, zeta = 1) under
Lees-Edwards shear at rate 1e-4 from OUT/minimum.txt, jamrheo's FIRE minimum of the same start.
Both files are written by `cargo run --release --example bench_start -- OUT` (benches/peers.sh).

Times: 'loop' is LAMMPS' own "Loop time" of the minimize/run command (no start-up, no input
reading), 'wall' the whole lmp process. Every final state is re-checked with common.evaluate.
Results: OUT/results/lammps.json.
"""
import argparse
import os
import re
import subprocess
import sys
from importlib import metadata

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import common  # noqa: E402

WORK = os.path.join(common.WORK, "lammps")


def lmp_binary():
    # from the installed distribution's file list: this script's own name shadows the package
    for f in metadata.files("lammps") or []:
        if f.name == "lmp" and f.parent.name == "lammps":
            return str(f.locate())
    raise SystemExit('the lammps wheel has no lmp executable: pip install "lammps[mpi]"')


def lmp_env():
    env = dict(os.environ, OMP_NUM_THREADS="1")
    for f in metadata.files("mpich") or []:
        if "libmpi.so" in str(f):
            lib = str(f.locate().parent)
            env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
            return env
    raise SystemExit('mpich wheel not found: pip install "lammps[mpi]"')


def write_data(path, cfg, triclinic=False):
    """A LAMMPS data file (atom types 1 = small, 2 = large); triclinic (tilt 0) for the shear."""
    with open(path, "w") as f:
        f.write("LAMMPS data file (jamrheo benchmark start)\n\n%d atoms\n2 atom types\n\n" % cfg["N"])
        f.write("0 %.17g xlo xhi\n0 %.17g ylo yhi\n-0.5 0.5 zlo zhi\n" % (cfg["L"], cfg["L"]))
        if triclinic:
            f.write("0 0 0 xy xz yz\n")
        f.write("\nMasses\n\n1 1.0\n2 1.0\n\nAtoms # atomic\n\n")
        for k, ((x, y), s) in enumerate(zip(cfg["pos"], cfg["species"])):
            f.write("%d %d %.17g %.17g 0.0\n" % (k + 1, int(s) + 1, x, y))


def run_lmp(deck, variables, log, ranks):
    cmd = [lmp_binary(), "-in", os.path.join(HERE, deck), "-log", log, "-screen", "none", "-nocite"]
    for k, v in variables.items():
        cmd += ["-var", k, str(v)]
    if ranks > 1:
        cmd = [os.path.join(os.path.dirname(sys.executable), "mpiexec.hydra"), "-n", str(ranks)] + cmd
    waited = common.wait_quiet()
    with common.LoadProbe() as lp:
        p = subprocess.run(cmd, env=lmp_env(), cwd=WORK, capture_output=True, text=True)
    txt = open(log).read() if os.path.exists(log) else ""
    if p.returncode != 0 or "ERROR" in txt:
        sys.stderr.write(p.stdout[-3000:] + p.stderr[-3000:] + "\n" + txt[-3000:])
        raise SystemExit("lmp failed: " + " ".join(cmd))
    loop = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs.*? for (\d+) steps", txt)
    return txt, dict(wall_s=lp.wall, loop_s=float(loop[-1][0]), procs=int(loop[-1][1]), steps=int(loop[-1][2]),
                     foreign_cores=lp.foreign_cores, waited_s=waited)


def read_dump(path, n):
    lines = open(path).readlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("ITEM: BOX BOUNDS"))
    xy = float(lines[i + 1].split()[2]) if "xy" in lines[i] else 0.0
    k = next(q for q, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    a = np.loadtxt(lines[k + 1:k + 1 + n])
    a = a[np.argsort(a[:, 0])]
    return a[:, 2:4], xy


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1, help="runs of each FIRE tolerance and of the shear run")
    ap.add_argument("--only", choices=["fire", "shear", "all"], default="all")
    ap.add_argument("--ftol", default="1e-12,1e-14", help="comma list of max per-atom |F| tolerances")
    ap.add_argument("--maxiter", type=int, default=2000000)
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--ranks", type=int, default=1, help="MPI ranks (the comparison uses 1)")
    a = ap.parse_args()
    os.makedirs(WORK, exist_ok=True)
    res = dict(wheel=metadata.version("lammps"), args=vars(a), fire={}, shear={})
    if a.only in ("fire", "all"):
        cfg = common.load_packing("start")
        data = os.path.join(WORK, "start.data")
        write_data(data, cfg)
        for ftol in a.ftol.split(","):
            recs = []
            for r in range(a.runs):
                dump = os.path.join(WORK, f"fire.{ftol}.{r}.dump")
                txt, rec = run_lmp("fire.lmp", dict(data=data, ftol=ftol, maxiter=a.maxiter, dump=dump),
                                   os.path.join(WORK, f"log.fire.{ftol}.{r}"), a.ranks)
                rec["stop"] = re.search(r"Stopping criterion = (.*)", txt).group(1).strip()
                m = re.search(r"Iterations, force evaluations = (\d+) (\d+)", txt)
                rec["iterations"], rec["force_evaluations"] = int(m.group(1)), int(m.group(2))
                rec["check"] = common.evaluate(read_dump(dump, cfg["N"])[0], cfg["diam"], cfg["L"])
                recs.append(rec)
                c = rec["check"]
                print(f"[LAMMPS FIRE max|F| < {ftol}, run {r}] loop {rec['loop_s']:.3f} s, {rec['iterations']} iterations "
                      f"({rec['loop_s'] / rec['iterations'] * 1e6:.1f} µs/iteration), stop '{rec['stop']}', "
                      f"E/N {c['e_per_particle']:.10g}, max|F| {c['max_f']:.3g}, mean|F| {c['mean_f']:.3g}, "
                      f"foreign load {rec['foreign_cores']:.2f} cores", flush=True)
            res["fire"][ftol] = dict(runs=recs, loop_s=common.stats([x["loop_s"] for x in recs]))
    if a.only in ("shear", "all"):
        cfg = common.load_packing("minimum")
        data = os.path.join(WORK, "minimum.data")
        write_data(data, cfg, triclinic=True)
        recs = []
        for r in range(a.runs):
            dump = os.path.join(WORK, f"shear.{r}.dump")
            txt, rec = run_lmp("overdamped.lmp", dict(data=data, steps=a.steps, rate=a.rate, dt=a.dt, dump=dump),
                               os.path.join(WORK, f"log.shear.{r}"), a.ranks)
            pos, xy = read_dump(dump, cfg["N"])
            rec["steps_per_s"] = rec["steps"] / rec["loop_s"]
            rec["neighbour_builds"] = int(re.search(r"Neighbor list builds = (\d+)", txt).group(1))
            rec["dangerous_builds"] = int(re.search(r"Dangerous builds = (\d+)", txt).group(1))
            rec["final_xy"] = xy
            rec["check"] = common.evaluate(pos, cfg["diam"], cfg["L"], xy=xy)
            recs.append(rec)
            c = rec["check"]
            print(f"[LAMMPS overdamped shear, run {r}] loop {rec['loop_s']:.3f} s, {rec['steps_per_s']:.0f} steps/s "
                  f"({1e6 / rec['steps_per_s']:.1f} µs/step), {rec['neighbour_builds']} builds "
                  f"({rec['dangerous_builds']} dangerous), final xy {xy:.6g}, E/N {c['e_per_particle']:.10g}, "
                  f"sxy {c['sxy']:.6g}, foreign load {rec['foreign_cores']:.2f} cores", flush=True)
        res["shear"] = dict(runs=recs, steps_per_s=common.stats([x["steps_per_s"] for x in recs]))
    print("saved", common.save_json("lammps.json", res))


if __name__ == "__main__":
    main()
