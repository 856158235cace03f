#!/usr/bin/env bash
# studies/paper: copy the small results of a `kiteguard study paper` folder here (its report,
# settings, stage times and every stage's JSON, markdown and figures; no records, theta, CSVs,
# re-flight journals or model arrays), then remake report.html from the copies.
# Usage: bash studies/paper/collect.sh RAW_STUDY_DIR   (re-run as stages finish)
set -euo pipefail
raw=${1:?usage: collect.sh RAW_STUDY_DIR}
here=$(cd "$(dirname "$0")" && pwd)
cd "$raw"
find . -path ./train_ss/csv -prune -o -type f \( -name '*.json' -o -name '*.md' -o -name '*.png' \
    -o -name 'features.csv' \) -not -name 'records.jsonl' -not -path '*/theta/*' \
    -not -path './evaluate/*/*' -not -path './mechanism/mechanism_runs/*' \
    -not -path './model/model.json' -print | while read -r f; do
    mkdir -p "$here/$(dirname "$f")"; cp "$f" "$here/$f"
done
kiteguard report "$here"
