#!/usr/bin/env bash
# The paper's five thresholds over more nominal cycles, beside the study's 2e4 (seeds
# 1 000 000 ..). Usage: run.sh [PART FIRST_SEED CYCLES]; the parts made so far:
#   bash run.sh                              # evaluate:  5e4 cycles, seeds 1 020 000 ..
#   bash run.sh evaluate2 1070000 100000     # evaluate2: 1e5 cycles, seeds 1 070 000 ..
#   bash run.sh evaluate3 1170000 50000      # evaluate3: 5e4 cycles, seeds 1 170 000 ..
# The misses journals are the study's own (same settings, so --resume keeps them): they are
# copied in first, and only the nominal cycles fly.
set -e
PART=${1:-evaluate}; FIRST=${2:-1020000}; CYCLES=${3:-50000}
. /work/venv/bin/activate
cd /work/main
S=/work/studies-raw/paper_scale/study
E=/work/studies-raw/paper_scale/fp_ext/$PART
PREDICTORS=(none threshold_8_ threshold_10_ threshold_12_ threshold_14_ threshold_16_)
for p in "${PREDICTORS[@]}"; do
    [ -d "$E/$p/fn" ] || { mkdir -p "$E/$p"; cp -r "$S/evaluate/$p/fn" "$E/$p/fn"; }
done
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard evaluate $S/test_ss --out $E --predictor threshold:0.08 \
    --predictor threshold:0.1 --predictor threshold:0.12 --predictor threshold:0.14 \
    --predictor threshold:0.16 --fp-seeds $CYCLES --first-seed $FIRST --workers 2 --resume \
    || rc=$?
echo "rc ${rc:-0}"; date -u +"end %FT%TZ"
