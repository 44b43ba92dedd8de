#!/usr/bin/env bash
# Submission at scale, two builds in one run: the 101 200-job grid of benches/engine.rs
# (400 seeds × (prepare + 126 packings + 126 aqs)) submitted by each `jamrheo` binary given,
# into a new SQLite file and (with JAMRHEO_BENCH_PG=postgres://…/db, a server whose user may
# create databases) a new PostgreSQL database, then submitted again (0 new jobs). Rounds
# alternate the binaries so both see the same load; `uptime` is printed before every round.
#
#   benches/submit.sh NEW [OLD] [ROUNDS]
#
# Prints one line per measurement: binary, store, what, wall s, user+sys CPU s.
set -euo pipefail
new=$(realpath "$1"); old=${2:+$(realpath "$2")}; rounds=${3:-3}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cat > "$work/bench.toml" <<'EOF'
version = 1
name = "bench"
n = 32
seeds = { count = 400, base = 0 }
[aqs]
dphi = { from = 1e-6, to = 1e-1, per_decade = 25 }
EOF
pg=${JAMRHEO_BENCH_PG:-}
measure() { # label store what -- command…
  local label=$1 store=$2 what=$3; shift 4
  /usr/bin/time -o "$work/time" -f "%e %U %S" "$@" >/dev/null 2>"$work/stderr" \
    || { echo "$label $store $what failed: $(tail -1 "$work/stderr")"; return 1; }
  read -r wall user sys <"$work/time"
  printf '%-6s %-10s %-7s wall %6.2f s  cpu %6.2f s\n' "$label" "$store" "$what" "$wall" "$(echo "$user + $sys" | bc)"
}
for r in $(seq "$rounds"); do
  echo "== round $r, load: $(uptime)"
  for bin in "$new" ${old:+"$old"}; do
    label=$([ "$bin" = "$new" ] && echo new || echo old)
    db="$work/$label-$r.db"
    measure "$label" sqlite submit -- "$bin" submit "$work/bench.toml" --db "$db"
    measure "$label" sqlite no-op -- "$bin" submit "$work/bench.toml" --db "$db"
    if [ -n "$pg" ]; then
      name="bench_${label}_$r"; base=${pg%/*}
      psql "$pg" -qc "drop database if exists $name" -c "create database $name" >/dev/null
      measure "$label" postgres submit -- "$bin" submit "$work/bench.toml" --db "$base/$name" --data "$work/$name.data"
      measure "$label" postgres no-op -- "$bin" submit "$work/bench.toml" --db "$base/$name" --data "$work/$name.data"
      psql "$pg" -qc "drop database $name" >/dev/null
    fi
  done
done
echo "== end, load: $(uptime)"
