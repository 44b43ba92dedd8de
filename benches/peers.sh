#!/usr/bin/env bash
# Side-by-side run: jamrheo's kernel benches and, where installed, the peers' scripts in
# ../shared/peers (LAMMPS, jax-md), in one run on this machine; prints the ratios.
#
#   benches/peers.sh                 # ours + every peer that is importable
#   PEERS_PYTHON=/path/to/venv/bin/python3 benches/peers.sh
#   PEERS_SKIP=1 benches/peers.sh    # ours only (with the recorded peer figures)
#
# Our figures come from the kernel bench's one-shot lines (`cargo bench --bench kernel --
# fire/ overdamped/`), the peers' from their own JSON results under $PEERS_OUT/results.
# LAMMPS needs `pip install "lammps[mpi]"`, jax-md `pip install jax-md`; a peer that does not
# import is reported as "not installed" and its recorded figure (../shared/peers/README.md)
# is used for the ratio, marked "recorded".
set -u
cd "$(dirname "$0")/.."
PEERS_DIR=${PEERS_DIR:-../shared/peers}
PY=${PEERS_PYTHON:-python3}
export PEERS_OUT=${PEERS_OUT:-${TMPDIR:-/tmp}/jamrheo-peers}
export PEERS_MAX_WAIT=${PEERS_MAX_WAIT:-0}
LOG=$(mktemp)
echo "== $(date -u +%FT%TZ)  $(uptime)"
echo "== jamrheo: cargo bench --bench kernel -- 'fire/|overdamped/'"
cargo bench --bench kernel -- 'fire/|overdamped/' 2>&1 | tee "$LOG" | grep -E "^(fire|overdamped)/|^  (vs|with|as)" || true
echo "== load after ours: $(uptime)"

lammps=recorded; jaxmd=recorded
if [ -z "${PEERS_SKIP:-}" ]; then
  if "$PY" -c "import lammps" 2>/dev/null; then
    echo "== LAMMPS: $PY $PEERS_DIR/bench_lammps.py --variants serial --runs 1 --dyn-runs 1"
    "$PY" "$PEERS_DIR/bench_lammps.py" --variants serial --runs 1 --dyn-runs 1 --tight 1e-14 && lammps=measured
  else
    echo "== LAMMPS: not installed for $PY (pip install \"lammps[mpi]\")"
  fi
  if "$PY" -c "import jax_md" 2>/dev/null; then
    echo "== jax-md: $PY $PEERS_DIR/bench_jaxmd.py --runs 1 --pin 1core"
    "$PY" "$PEERS_DIR/bench_jaxmd.py" --runs 1 --pin 1core && jaxmd=measured
  else
    echo "== jax-md: not installed for $PY (pip install jax-md)"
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
    "fire_us": grab(r"fire/n1156_from_shared_start \(FireParameters::default\(\)\):.*?([\d.]+) µs/iteration"),
    "fire_s": grab(r"FireParameters::default\(\)\):.*?wall ([\d.]+) s"),
    "od_us": grab(r"as the peers' benchmark B.*?s, ([\d.]+) µs/step"),
}
# recorded figures (../shared/peers/README.md, one core of this kind of machine)
peers = {"LAMMPS": dict(fire_us=42.0, fire_s=0.282, od_us=24.9, src="recorded"),
         "jax-md": dict(fire_us=155.0, fire_s=1.67, od_us=70.9, src="recorded")}
def load(name):
    p = os.path.join(results, name)
    return json.load(open(p)) if os.path.exists(p) else None
if lammps_src == "measured" and (j := load("lammps.json")):
    try:
        t = j["min"]["serial_tight"]["runs"][0]
        s = j["dyn"]["serial"]["runs"][0]
        peers["LAMMPS"] = dict(fire_us=t["loop_s"] / t["iterations"] * 1e6, fire_s=t["loop_s"],
                               od_us=1e6 / s["steps_per_s"], src="measured now")
    except (KeyError, IndexError, TypeError) as e:
        print("LAMMPS results unreadable:", e)
print("\n| quantity | jamrheo | LAMMPS | ratio | jax-md | ratio |")
print("|---|---|---|---|---|---|")
rows = [("FIRE µs/iteration", "fire_us"), ("FIRE time to converge, s", "fire_s"),
        ("overdamped µs/step", "od_us")]
for label, k in rows:
    o = ours[k]
    cells = [f"{o:.3g}" if o else "n/a"]
    for p in ("LAMMPS", "jax-md"):
        v = peers[p][k]
        cells += [f"{v:.3g} ({peers[p]['src']})", f"{v / o:.2f}×" if o else "n/a"]
    print(f"| {label} | " + " | ".join(cells) + " |")
print("(ratio = peer time / ours: > 1 means jamrheo is faster)")
PY
rm -f "$LOG"
