#!/usr/bin/env bash
# The whole `paper` scale in one run, the cores to itself, into a fresh folder: its wall
# time is the pipeline's, stage by stage (NEW/stages.json); compare.py then checks that it
# made the committed results of studies/paper.
# Usage: bash studies/paper/scale_cost/run.sh [NEW]   (default /work/studies-raw/paper_scale/scale_cost)
set -euo pipefail
NEW=${1:-/work/studies-raw/paper_scale/scale_cost}
cd "$(dirname "$0")/../../.."
date -u +"start %FT%TZ"
rc=0
/usr/bin/time -v kiteguard study paper --out "$NEW" --workers 2 || rc=$?
echo "rc $rc"; date -u +"end %FT%TZ"
exit $rc
