#!/usr/bin/env bash
# Regression guard (not part of CI timing): runs the criterion kernel benches and compares
# each benchmark's median against the figures recorded in benches/recorded.json; flags every
# slowdown above the threshold (default 10 %) and exits 1 if there is one.
#
#   benches/regression.sh            # run the benches, compare, exit 1 on a > 10 % slowdown
#   benches/regression.sh --no-run   # compare the last run's target/criterion results only
#   benches/regression.sh --record   # run, then record the figures as the new reference
#   benches/regression.sh --record-last  # record the last run's results without running
#   THRESHOLD=0.15 benches/regression.sh
#
# The machine is shared and noisy (±10 % between runs): the load (`uptime`) is printed with
# the figures and stored with a recording; rerun a flagged benchmark on a quiet machine, or
# compare instruction counts (valgrind --tool=callgrind target/release/examples/kernel_profile)
# before believing a flag.
set -u
cd "$(dirname "$0")/.."
mode=${1:-}
if [ "$mode" != "--no-run" ] && [ "$mode" != "--record-last" ]; then
  echo "== $(date -u +%FT%TZ) load: $(uptime)"
  cargo bench --bench kernel 2>&1 \
    | grep -E "^[a-z_]+/[a-z0-9_.-]+ +time:|time:" || true
fi
echo "== load: $(uptime)"
python3 - "$mode" "${THRESHOLD:-0.10}" "$(uptime)" <<'PY'
import json, os, sys, glob
mode, threshold, load = sys.argv[1], float(sys.argv[2]), sys.argv[3]
root = "target/criterion"
now = {}
for est in glob.glob(f"{root}/*/*/new/estimates.json"):
    parts = est.split("/")
    name = f"{parts[-4]}/{parts[-3]}"
    now[name] = json.load(open(est))["median"]["point_estimate"]  # ns per iteration
rec_path = "benches/recorded.json"
if mode in ("--record", "--record-last"):
    json.dump({"load": load, "median_ns": dict(sorted(now.items()))}, open(rec_path, "w"), indent=1)
    print(f"recorded {len(now)} figures in {rec_path}")
    sys.exit(0)
rec = json.load(open(rec_path))
print(f"reference recorded at load: {rec.get('load', '?').strip()}")
bad = 0
for name, ref in sorted(rec["median_ns"].items()):
    if name not in now:
        print(f"  {name:40s} not run")
        continue
    change = now[name] / ref - 1
    flag = "SLOWER > {:.0f} %".format(threshold * 100) if change > threshold else ""
    bad += bool(flag)
    print(f"  {name:40s} {ref/1e3:12.2f} µs -> {now[name]/1e3:12.2f} µs  {change*100:+6.1f} %  {flag}")
sys.exit(1 if bad else 0)
PY
