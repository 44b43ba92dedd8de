#!/usr/bin/env bash
# Rewrites the cost block of campaign files with the output of `jamrheo plan` (built-in cost
# model, no database, so every job is new): the lines between "# --- plan" and
# "# --- end of plan ---", inserted after the file's leading comment when absent.
#   bash campaigns/plan-comments.sh [FILE…]        (default: every campaigns/*.toml)
# Paper campaigns are planned on 128 kernel threads, the small ones on 2.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${JAMRHEO:-target/release/jamrheo}
[ -x "$bin" ] || cargo build --release --quiet
none="$(mktemp -d)/none.db" # never created: `plan` writes nothing
files=("$@")
[ ${#files[@]} -gt 0 ] || files=(campaigns/*.toml)
for f in "${files[@]}"; do
  case "$(basename "$f")" in
    paper-*) k=128 ;;
    *) k=2 ;;
  esac
  block="$(mktemp)"
  {
    echo "# --- plan: \`jamrheo plan $(basename "$f") --threads $k\` on an empty database (rewritten by campaigns/plan-comments.sh)"
    "$bin" plan "$f" --db "$none" --threads "$k" | sed 's/^/#   /'
    echo "# --- end of plan ---"
  } >"$block"
  awk -v blockfile="$block" '
    function emit() { while ((getline l < blockfile) > 0) print l; close(blockfile); done = 1 }
    /^# --- plan/ { skip = 1; next }
    skip && /^# --- end of plan ---/ { skip = 0; emit(); next }
    skip { next }
    !done && !/^#/ { emit() }
    { print }
  ' "$f" >"$f.tmp"
  mv "$f.tmp" "$f"
  rm -f "$block"
  echo "$f"
done
