"""The records of the cost model's calibration (src/engine/calibration/*.json, read by
`engine::cost`): every succeeded job of an SQLite job database with its kind, parameters,
inputs, campaigns, grid point, recorded force evaluations, CPU seconds and host.

    python3 benches/support/cost_records.py DB OUT.json
"""
import json
import sqlite3
import sys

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
