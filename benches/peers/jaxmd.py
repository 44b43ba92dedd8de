#!/usr/bin/env python3
"""jax-md on the benchmark workload (pip install jax-md; CPU jaxlib, float64 via jax_enable_x64).

  python3 benches/peers/jaxmd.py                       # FIRE and shear, 1 run each, one core
  python3 benches/peers/jaxmd.py --only fire --runs 3 --crit max --ftol 1e-12

Every measured run is a fresh Python process (so 'incl. compile' really includes tracing and
XLA compilation); inside it the same jitted program is re-run for the compile-excluded time.

FIRE: jax_md.minimize.fire_descent (Bitzek et al. 2006 as shipped: dt_start 0.1, dt_max 0.4,
n_min 5, f_inc 1.1, f_dec 0.5, alpha 0.1, f_alpha 0.99) with energy.soft_sphere_neighbor_list
(alpha = 2: U = (eps/2)(1 - r/sigma)^2, sigma = (D_j + D_k)/2 per species pair) from
OUT/start.txt, the whole loop in one lax.while_loop that stops when the chosen norm of the
forces (max_i |F_i| or mean_i |F_i|) is below FTOL.
Overdamped shear: explicit Euler R += dt F / zeta in fractional coordinates of
space.periodic_general with box [[L, g L], [0, L]], g += rate dt per step (Lees-Edwards: the
affine advection comes from keeping fractional coordinates while the box tilts), from
OUT/minimum.txt (jamrheo's FIRE minimum of the same start). jax-md's neighbour-list rebuild test
ignores the box deformation, so the list gets an extra margin (SHEAR_MARGIN) on the cutoff and
is force-rebuilt at the start of every CHUNK steps (strain per chunk × cutoff < margin).
Results: OUT/results/jaxmd.json.
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

CHUNK = 1000
SHEAR_MARGIN = 0.005


def build(name, skin, fractional, margin=0.0):
    from functools import partial

    import jax.numpy as jnp
    from jax_md import energy, partition, space

    import common
    cfg = common.load_packing(name)
    L = cfg["L"]
    sigma = jnp.array([[1.0, 1.2], [1.2, 1.4]])
    species = jnp.array(cfg["species"], dtype=jnp.int32)
    nlf = partial(partition.neighbor_list)
    if margin:
        def nlf(d, b, rc, thr, **kw):
            return partition.neighbor_list(d, b, rc + margin, thr, **kw)
    if fractional:
        box = jnp.array([[L, 0.0], [0.0, L]])
        disp, shift = space.periodic_general(box, fractional_coordinates=True)
    else:
        box = L
        disp, shift = space.periodic(L)
    neighbor_fn, energy_fn = energy.soft_sphere_neighbor_list(
        disp, box, species=species, sigma=sigma, epsilon=1.0, alpha=2.0, dr_threshold=skin,
        fractional_coordinates=fractional, format=partition.NeighborListFormat.OrderedSparse,
        neighbor_list_fn=nlf)
    return cfg, L, shift, neighbor_fn, energy_fn


def worker_fire(a):
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    from jax_md import minimize

    import common
    t_start = time.perf_counter()
    cfg, L, shift, neighbor_fn, energy_fn = build("start", a.skin, False)
    R0 = jnp.array(cfg["pos"])
    nbrs0 = neighbor_fn.allocate(R0)
    fire_init, fire_apply = minimize.fire_descent(energy_fn, shift, dt_start=0.1, dt_max=0.4)
    tol2 = a.ftol ** 2

    def norm2(F):  # the squared stopping measure
        if a.crit == "mean":
            return jnp.mean(jnp.sqrt(jnp.sum(F * F, axis=1))) ** 2
        return jnp.max(jnp.sum(F * F, axis=1))

    def run(state, nbrs, it0):
        def cond(c):
            s, nb, i = c
            return (norm2(s.force) >= tol2) & (i < a.maxiter) & (nb.did_buffer_overflow == 0)

        def body(c):
            s, nb, i = c
            s = fire_apply(s, neighbor=nb)
            return s, nb.update(s.position), i + 1

        return jax.lax.while_loop(cond, body, (state, nbrs, it0))

    state0 = jax.jit(lambda R, nb: fire_init(R, neighbor=nb))(R0, nbrs0)
    t_c0 = time.perf_counter()
    run_c = jax.jit(run).lower(state0, nbrs0, jnp.int32(0)).compile()
    t_compile = time.perf_counter() - t_c0
    run_j = jax.jit(run)  # after a re-allocation (new static shapes: retrace)

    def full(state, nbrs):
        it, reallocs, fn = jnp.int32(0), 0, run_c
        while True:
            state, nbrs_new, it = fn(state, nbrs, it)
            jax.block_until_ready(state.position)
            if int(nbrs_new.did_buffer_overflow) == 0:
                return state, nbrs_new, int(it), reallocs
            reallocs += 1  # the state is still valid (made with the old list): grow the list
            nbrs, fn = neighbor_fn.allocate(state.position), run_j

    state, nbrs, iterations, reallocs = full(state0, nbrs0)
    t_first = time.perf_counter() - t_start
    reps = []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        _, _, again, _ = full(state0, nbrs0)
        reps.append(time.perf_counter() - t0)
        assert again == iterations
    check = common.evaluate(np.mod(np.asarray(state.position), L), cfg["diam"], L)
    return dict(t_first_incl_compile=t_first, t_compile=t_compile, t_excl_compile=reps,
                iterations=iterations, reallocs=reallocs, check=check)


def worker_shear(a):
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    from jax_md import dataclasses, quantity

    import common
    t_start = time.perf_counter()
    cfg, L, shift, neighbor_fn, energy_fn = build("minimum", a.skin, True, SHEAR_MARGIN)
    S0 = jnp.array(np.mod(cfg["pos"] / L, 1.0))
    force_fn = quantity.force(energy_fn)
    dt, rate = a.dt, a.rate
    assert rate * dt * CHUNK * (1.4 + SHEAR_MARGIN + a.skin) < SHEAR_MARGIN

    def boxof(g):
        return jnp.array([[L, g * L], [0.0, L]])

    def chunk(S, nbrs, step0):
        # forced rebuild: pretend every disc moved half a box since the last build
        nbrs = dataclasses.replace(nbrs, reference_position=jnp.mod(S + 0.5, 1.0))
        nbrs = nbrs.update(S, box=boxof(step0 * rate * dt))

        def body(i, c):
            S, nb = c
            g = (step0 + i) * (rate * dt)
            box = boxof(g)
            S = shift(S, force_fn(S, neighbor=nb, box=box) * dt, box=box)  # zeta = 1
            return S, nb.update(S, box=boxof(g + rate * dt))

        return jax.lax.fori_loop(0, CHUNK, body, (S, nbrs))

    nbrs0 = neighbor_fn.allocate(S0, box=boxof(0.0))
    t_c0 = time.perf_counter()
    chunk_c = jax.jit(chunk).lower(S0, nbrs0, 0).compile()
    t_compile = time.perf_counter() - t_c0
    assert a.steps % CHUNK == 0

    def full(S, nbrs):
        step, reallocs = 0, 0
        while step < a.steps:
            S1, nb1 = chunk_c(S, nbrs, step)
            jax.block_until_ready(S1)
            # jax-md 0.2.29 sets bit 8 (MALFORMED_BOX) for every valid upper-triangular box, so
            # only the overflow bits 1|2|4 count
            if int(nb1.error.code) & 7:
                reallocs += 1
                nbrs = neighbor_fn.allocate(S, box=boxof(step * rate * dt))
                continue
            S, nbrs, step = S1, nb1, step + CHUNK
        return S, nbrs, reallocs

    S, nbrs, reallocs = full(S0, nbrs0)
    t_first = time.perf_counter() - t_start
    t0 = time.perf_counter()
    S, nbrs, _ = full(S0, nbrs0)
    t_run = time.perf_counter() - t0
    g = a.steps * rate * dt
    pos = np.asarray(S) @ np.array([[L, g * L], [0.0, L]]).T
    check = common.evaluate(pos, cfg["diam"], L, xy=g * L)
    return dict(t_first_incl_compile=t_first, t_compile=t_compile, t_run_excl_compile=t_run,
                steps=a.steps, steps_per_s=a.steps / t_run, reallocs=reallocs, final_xy=g * L, check=check)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1, help="fresh processes per benchmark")
    ap.add_argument("--reps", type=int, default=2, help="compile-excluded FIRE repeats inside one process")
    ap.add_argument("--only", choices=["fire", "shear", "all"], default="all")
    ap.add_argument("--pin", choices=["1core", "all"], default="1core", help="1core: taskset -c 0")
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--crit", choices=["max", "mean"], default="mean",
                    help="FIRE stops on max_i |F_i| or on mean_i |F_i| (jamrheo's criterion)")
    ap.add_argument("--ftol", type=float, default=1e-14)
    ap.add_argument("--maxiter", type=int, default=500000)
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--worker", choices=["fire", "shear"])
    a = ap.parse_args()
    if a.worker:
        out = worker_fire(a) if a.worker == "fire" else worker_shear(a)
        print("RESULT " + json.dumps(out))
        return

    from importlib import metadata

    import common
    res = dict(jax=metadata.version("jax"), jax_md=metadata.version("jax-md"), args=vars(a))
    for mode in ("fire", "shear"):
        if a.only not in (mode, "all"):
            continue
        recs = []
        for r in range(a.runs):
            cmd = [sys.executable, os.path.abspath(__file__), "--worker", mode]
            for k in ("skin", "crit", "ftol", "maxiter", "steps", "rate", "dt", "reps"):
                cmd += ["--" + k, repr(getattr(a, k)) if isinstance(getattr(a, k), float) else str(getattr(a, k))]
            if a.pin == "1core":
                cmd = ["taskset", "-c", "0"] + cmd
            waited = common.wait_quiet()
            with common.LoadProbe() as lp:
                p = subprocess.run(cmd, capture_output=True, text=True)
            line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
            if p.returncode != 0 or not line:
                sys.stderr.write(p.stdout[-3000:] + p.stderr[-5000:])
                raise SystemExit("worker failed: " + " ".join(cmd))
            rec = json.loads(line[0][7:])
            rec.update(foreign_cores=lp.foreign_cores, waited_s=waited)
            recs.append(rec)
            c = rec["check"]
            if mode == "fire":
                best = min(rec["t_excl_compile"])
                print(f"[jax-md FIRE {a.crit}|F| < {a.ftol:g}, run {r}] {best:.3f} s excl. compile "
                      f"({rec['t_first_incl_compile']:.3f} s incl.), {rec['iterations']} iterations "
                      f"({best / rec['iterations'] * 1e6:.1f} µs/iteration), E/N {c['e_per_particle']:.10g}, "
                      f"max|F| {c['max_f']:.3g}, mean|F| {c['mean_f']:.3g}, foreign load {lp.foreign_cores:.2f} cores",
                      flush=True)
            else:
                print(f"[jax-md overdamped shear, run {r}] {rec['steps_per_s']:.0f} steps/s excl. compile "
                      f"({1e6 / rec['steps_per_s']:.1f} µs/step), reallocs {rec['reallocs']}, "
                      f"E/N {c['e_per_particle']:.10g}, sxy {c['sxy']:.6g}, foreign load {lp.foreign_cores:.2f} cores",
                      flush=True)
        res[mode] = dict(runs=recs)
    print("saved", common.save_json("jaxmd.json", res))


if __name__ == "__main__":
    main()
