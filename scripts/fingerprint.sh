#!/usr/bin/env bash
# Behaviour fingerprint: the SHA-256 of every result file the command line writes for the
# shipped scenarios — the reproduce report and its tables, each scenario's metrics.json and
# trajectory.csv, and the files of a small sweep. Run it with two builds (before and after a
# change that must not change behaviour) and compare the two listings with `diff`.
#
#   scripts/fingerprint.sh path/to/ismh OUT_DIR > fingerprint.txt
set -euo pipefail
bin=$(realpath "$1")
out=$2
here=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$out"
mkdir -p "$out"
cd "$here"
"$bin" --quiet reproduce --out "$out/reproduce" >/dev/null
for f in scenarios/*.toml scenarios/*.json; do
  name=$(basename "$f")
  "$bin" --quiet run "$f" --out "$out/run/$name" --no-plots >/dev/null 2>&1 || true
done
"$bin" --quiet sweep scenarios/paper_sim1_ismh.toml --set simulation.end=0.2 \
  --set controller.k_pc=40,50 --sample 'plant.k=uniform(90,110)' --samples 2 --seed 7 \
  --out "$out/sweep" >/dev/null
cd "$out"
find . -type f \( -name '*.md' -o -name '*.json' -o -name '*.jsonl' -o -name '*.csv' -o -name '*.svg' \) \
  | LC_ALL=C sort | xargs sha256sum
