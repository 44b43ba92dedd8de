#!/usr/bin/env bash
# Records half of the cost model's built-in calibration (src/engine/calibration/, read by
# `engine::cost`, tested by tests/cost_model.rs): the README's example campaign run to
# completion at N = 128 (4 seeds) and N = 256 (2 seeds), on Euler and on RKC, into one SQLite
# database, then every succeeded job's kind, parameters, inputs, grid point, recorded force
# evaluations and CPU seconds (benches/support/cost_records.py) as
# src/engine/calibration/readme.json. The other half is benches/paper_sample.sh.
#
#   benches/cost_model.sh [WORKDIR]      # about 20 CPU-minutes on a 2-vCPU VM
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-${TMPDIR:-/tmp}/jamrheo-cost}
mkdir -p "$work"
cargo build --release --quiet --bin jamrheo
base=$(awk '/^```toml/ { block++; next } /^```/ { if (block == 1) exit; next } block == 1' README.md)
for n in 128 256; do
  seeds=4; [ "$n" = 256 ] && seeds=2
  for integrator in euler rkc; do
    f="$work/readme-$n-$integrator.toml"
    printf '%s\n' "$base" | sed "s/^n = 256/n = $n/; s/^name = \"mine\"/name = \"readme-$n-$integrator\"/; \
      s/^seeds = { count = 4, base = 1 }/seeds = { count = $seeds, base = 1 }/" > "$f"
    if [ "$integrator" = rkc ]; then
      sed -i 's/^\[step\].*/[step]\nintegrator = "rkc"/; s/^\[oscillatory\].*/[oscillatory]\nintegrator = "rkc"/' "$f"
    fi
    echo "== $f  $(uptime)"
    target/release/jamrheo run "$f" --db "$work/cost.db" -j 1 | tail -3
  done
done
python3 benches/support/cost_records.py "$work/cost.db" src/engine/calibration/readme.json
