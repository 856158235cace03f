#!/usr/bin/env bash
# The avoidance manoeuvre on forced flags (see README.md here): tests/benchmarks/bench_avoidance.py
# per setting, then summary.json from its printed lines.
# Usage: bash studies/avoidance/run.sh RAW_DIR [SEEDS]   (about 20 s per setting at 20 seeds)
set -euo pipefail
raw=${1:?usage: run.sh RAW_DIR [SEEDS]}
seeds=${2:-20}
here=$(cd "$(dirname "$0")" && pwd)
bench="$here/../../tests/benchmarks/bench_avoidance.py"
C=components.controller.parameters
T=components.tether_winch.parameters
mkdir -p "$raw"
flags() {  # name scenario overrides...
    local name=$1 scenario=$2; shift 2
    local sets=(); for o in "$@"; do sets+=(--set "$o"); done
    python3 "$bench" "$scenario" --seeds "$seeds" "${sets[@]}" > "$raw/$name.jsonl"
}
flags paper_pi paper $C.winch_avoidance_feedforward=false
flags paper paper
flags paper_20_segments paper $T.segments=20
flags paper_no_tether_drag paper $T.rho=0
flags project project
python3 - "$raw" "$here/summary.json" <<'PY'
import json, sys
from pathlib import Path
raw, out = Path(sys.argv[1]), Path(sys.argv[2])
summary = {}
for name in ("paper_pi", "paper", "paper_20_segments", "paper_no_tether_drag", "project"):
    lines = [json.loads(line) for line in (raw / f"{name}.jsonl").read_text().splitlines()]
    summary[name] = {**lines[-1], "flags": lines[:-1]}
out.write_text(json.dumps(summary, indent=1) + "\n")
PY
