#!/usr/bin/env bash
# Records what the cost model is tested against (tests/cost_model.rs): the README's example
# campaign run to completion at N = 128 (4 seeds) and N = 256 (2 seeds), on Euler and on RKC,
# into one SQLite database, then every succeeded job's kind, parameters, N, grid point, recorded
# force evaluations and CPU seconds as tests/data/cost/readme.json.
#
#   benches/cost_model.sh [WORKDIR]      # about 2 core-hours on a 2-vCPU VM
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-${TMPDIR:-/tmp}/jamrheo-cost}
mkdir -p "$work"
cargo build --release --quiet --bin jamrheo
base=$(sed -n '/^```toml/,/^```/p' README.md | sed '1d;$d')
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
python3 - "$work/cost.db" tests/data/cost/readme.json <<'PY'
import json, sqlite3, sys
db, out = sys.argv[1:]
con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
rows = con.execute("""
  select j.key, j.kind, j.dphi, j.gamma, j.omega, j.parameters, j.provenance,
         (select group_concat(c.name) from campaign_jobs cj join campaigns c on c.id = cj.campaign_id
           where cj.job_key = j.key),
         (select value from results r where r.job_id = j.id and r.name = 'force_evaluations'),
         (select group_concat(d.dep_key) from job_deps d where d.job_key = j.key)
  from jobs j where j.state = 'succeeded' order by j.id""").fetchall()
jobs = []
for key, kind, dphi, gamma, omega, params, prov, campaigns, fe, inputs in rows:
    p = json.loads(prov)
    jobs.append(dict(key=key, kind=kind, dphi=dphi, gamma=gamma, omega=omega, parameters=json.loads(params),
                     campaigns=sorted((campaigns or "").split(",")), inputs=(inputs or "").split(",") if inputs else [],
                     force_evaluations=fe, cpu_seconds=p.get("cpu_seconds"), host=p.get("host")))
json.dump(dict(jobs=jobs), open(out, "w"), indent=1)
print(f"{len(jobs)} jobs -> {out}")
PY
