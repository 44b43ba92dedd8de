#!/usr/bin/env bash
# The other half of the cost model's built-in calibration (src/engine/calibration/, read by
# `engine::cost`, tested by tests/cost_model.rs; the first half is benches/cost_model.sh):
# benches/cost/paper-sample.toml, three seeds of one grid point per protocol of the paper
# campaigns at N = 1156, run to completion; its jobs' records (benches/support/cost_records.py)
# as src/engine/calibration/paper-sample.json. Then, for docs/benchmarks.md, the measured CPU
# time per protocol of the sample, and `jamrheo plan` of campaigns/paper-*.toml on RKC and on
# Euler with the built-in calibration (rebuild after the records change: they are compiled in).
#
#   benches/paper_sample.sh [WORKDIR] [THREADS]    # about 1.5 CPU-hours on a 2-vCPU VM
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-${TMPDIR:-/tmp}/jamrheo-paper-sample}; threads=${2:-2}
mkdir -p "$work"
cargo build --release --quiet --bin jamrheo
echo "== $(uptime)"
target/release/jamrheo run benches/cost/paper-sample.toml --db "$work/sample.db" -j "$threads" | tail -3
python3 benches/support/cost_records.py "$work/sample.db" src/engine/calibration/paper-sample.json
echo "== measured CPU seconds per job of the sample (N = 1156)"
sqlite3 -column -header "file:$work/sample.db?mode=ro" "
  select kind, count(*) as jobs, round(min(json_extract(provenance, '$.cpu_seconds')), 1) as min_s,
         round(avg(json_extract(provenance, '$.cpu_seconds')), 1) as mean_s,
         round(max(json_extract(provenance, '$.cpu_seconds')), 1) as max_s
  from jobs where state = 'succeeded' group by kind order by min(id)"
for c in relaxation oscillatory modes; do
  for integrator in rkc euler; do
    f="$work/paper-$c-$integrator.toml"
    sed "s/^integrator = \"rkc\"/integrator = \"$integrator\"/" "campaigns/paper-$c.toml" > "$f"
    echo "== campaigns/paper-$c.toml on $integrator, built-in calibration"
    target/release/jamrheo plan "$f" --db "$work/no-such.db" -j 128 2>/dev/null | tail -n +2
  done
done
