#!/usr/bin/env bash
# The paper study's evaluation stage flown again with compiled steps (fmus/common/compiled.py):
# the same predictors, seeds and test study as the pipeline's stage, into a fresh folder, so
# its wall time is the stage's alone; compare.py then checks that every flight is the same.
# Usage: bash studies/paper/eval_cost/run.sh [RAW]  (RAW: the paper study's raw folder's parent)
set -euo pipefail
RAW=${1:-/work/studies-raw/paper_scale}
S=$RAW/study
cd "$(dirname "$0")/../../.."
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard evaluate "$S/test_ss" --out "$RAW/eval_cost/evaluate" \
    --predictor threshold:0.08 --predictor threshold:0.1 --predictor threshold:0.12 \
    --predictor threshold:0.14 --predictor threshold:0.16 --predictor "svm:$S/model" \
    --fp-seeds 20000 --first-seed 1000000 --workers 2 --resume
echo "rc $?"; date -u +"end %FT%TZ"
