#!/usr/bin/env bash
# jamrheo's kernel benches and, where installed, LAMMPS and jax-md doing the same work
# (benches/peers/), in one run on this machine; prints the ratios.
#
#   benches/peers.sh                 # jamrheo + every comparison tool that imports
#   PEERS_PYTHON=/path/to/venv/bin/python3 benches/peers.sh
#   PEERS_SKIP=1 benches/peers.sh    # jamrheo only (ratios to the recorded figures)
#
# The workload (benches/support/start.rs): N = 1156 discs at φ = 0.86 from a random start that
# jamrheo generates from a fixed seed; `cargo run --release --example bench_start` writes it and
# its FIRE minimum as text for the Python scripts. jamrheo's figures come from the kernel bench's
# one-shot lines (`cargo bench --bench kernel -- 'fire/|overdamped/'`), the others' from their
# JSON results under $PEERS_OUT/results. LAMMPS needs `pip install "lammps[mpi]"`, jax-md
# `pip install jax-md` (both need numpy); a tool that does not import is reported as "not
# installed" and its recorded figure (docs/benchmarks.md) is used for the ratio, marked "recorded".
set -u
cd "$(dirname "$0")/.."
PY=${PEERS_PYTHON:-python3}
export PEERS_OUT=${PEERS_OUT:-${TMPDIR:-/tmp}/jamrheo-peers}
export PEERS_MAX_WAIT=${PEERS_MAX_WAIT:-0}
LOG=$(mktemp)
echo "== $(date -u +%FT%TZ)  $(uptime)"
echo "== jamrheo: cargo bench --bench kernel -- 'fire/|overdamped/'"
cargo bench --bench kernel -- 'fire/|overdamped/' 2>&1 | tee "$LOG" | grep -E "^(fire|overdamped)/|^  (vs|with|as)" || true
echo "== load after jamrheo: $(uptime)"

lammps=recorded; jaxmd=recorded
if [ -z "${PEERS_SKIP:-}" ]; then
  echo "== the start for the other tools: cargo run --release --example bench_start -- $PEERS_OUT"
  cargo run --quiet --release --example bench_start -- "$PEERS_OUT" || exit 1
  if "$PY" -c "import lammps, numpy" 2>/dev/null; then
    echo "== LAMMPS: $PY benches/peers/lammps.py --ftol 1e-14"
    "$PY" benches/peers/lammps.py --ftol 1e-14 && lammps=measured
  else
    echo "== LAMMPS: not installed for $PY (pip install \"lammps[mpi]\" numpy)"
  fi
  if "$PY" -c "import jax_md, numpy" 2>/dev/null; then
    echo "== jax-md: $PY benches/peers/jaxmd.py --crit mean --ftol 1e-14"
    "$PY" benches/peers/jaxmd.py --crit mean --ftol 1e-14 && jaxmd=measured
  else
    echo "== jax-md: not installed for $PY (pip install jax-md numpy)"
  fi
fi

python3 - "$LOG" "$PEERS_OUT/results" "$lammps" "$jaxmd" <<'PY'
import json, os, re, sys
log, results, lammps_src, jax_src = sys.argv[1:]
txt = open(log).read()
def grab(pat):
    m = re.search(pat, txt)
    return float(m.group(1)) if m else None
ours = {
    "fire_us": grab(r"fire/n1156_from_random_start \(FireParameters::default\(\)\):.*?([\d.]+) µs/iteration"),
    "fire_s": grab(r"FireParameters::default\(\)\):.*?wall ([\d.]+) s"),
    "wide_s": grab(r"with the LAMMPS/jax-md step .*?iterations, ([\d.]+) s"),
    "od_us": grab(r"as the comparison scripts' overdamped run.*?s, ([\d.]+) µs/step"),
}
# recorded figures (docs/benchmarks.md: one core of a 2-vCPU Xeon VM, a random start of the same
# ensemble with another seed, so FIRE totals differ by the start's luck as well)
tools = {"LAMMPS": dict(fire_us=42.0, fire_s=0.282, od_us=24.9, src="recorded"),
         "jax-md": dict(fire_us=155.0, fire_s=1.67, od_us=70.9, src="recorded")}
def load(name):
    p = os.path.join(results, name)
    return json.load(open(p)) if os.path.exists(p) else None
try:
    if lammps_src == "measured" and (j := load("lammps.json")):
        f, s = j["fire"]["1e-14"]["runs"][0], j["shear"]["runs"][0]
        tools["LAMMPS"] = dict(fire_us=f["loop_s"] / f["iterations"] * 1e6, fire_s=f["loop_s"],
                               od_us=1e6 / s["steps_per_s"], src="measured now")
except (KeyError, IndexError, TypeError) as e:
    print("LAMMPS results unreadable:", e)
try:
    if jax_src == "measured" and (j := load("jaxmd.json")):
        f, s = j["fire"]["runs"][0], j["shear"]["runs"][0]
        best = min(f["t_excl_compile"])
        tools["jax-md"] = dict(fire_us=best / f["iterations"] * 1e6, fire_s=best,
                               od_us=1e6 / s["steps_per_s"], src="measured now")
except (KeyError, IndexError, TypeError) as e:
    print("jax-md results unreadable:", e)
print("\n| quantity | jamrheo | LAMMPS | ratio | jax-md | ratio |")
print("|---|---|---|---|---|---|")
rows = [("FIRE µs/iteration", "fire_us", "fire_us"),
        ("FIRE time to converge (jamrheo: the paper's Δt), s", "fire_s", "fire_s"),
        ("FIRE time to converge (jamrheo: the others' Δt 0.1–0.4), s", "wide_s", "fire_s"),
        ("overdamped shear µs/step", "od_us", "od_us")]
for label, k, kt in rows:
    o = ours[k]
    cells = [f"{o:.3g}" if o else "n/a"]
    for t in ("LAMMPS", "jax-md"):
        v = tools[t][kt]
        cells += [f"{v:.3g} ({tools[t]['src']})", f"{v / o:.2f}×" if o else "n/a"]
    print(f"| {label} | " + " | ".join(cells) + " |")
print("(ratio = the other tool's time / jamrheo's: > 1 means jamrheo is faster)")
PY
rm -f "$LOG"
