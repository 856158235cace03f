#!/usr/bin/env bash
# The paper's CV reading of the feature selection on the training study of studies/paper:
# the same windows, hold-out and final fit as studies/paper/model, only --selection-cv
# balanced (SMOTE on all windows once, 10 stratified folds of the balanced set). Then
# summarise.py writes this folder's training.json and copies the model's tables and figure.
# Usage: bash studies/paper/cv_balanced/run.sh [RAW]   (default /work/studies-raw/paper_scale/study)
set -euo pipefail
RAW=${1:-/work/studies-raw/paper_scale/study}
HERE=$(cd "$(dirname "$0")" && pwd)
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard train "$RAW/train_ss" --out "$RAW/model_cv_balanced" \
    --window-shift 6 --components 500 --jobs 2 --selection-cv balanced
date -u +"end %FT%TZ"
python "$HERE/summarise.py" "$RAW/model_cv_balanced" "$HERE"
