#!/usr/bin/env bash
# The paper's five thresholds over 5e4 more nominal cycles (seeds 1 020 000 ..), beside the
# study's 2e4 (seeds 1 000 000 ..): Pr(FP) at +12 % and +14 % from 7e4 cycles in all. The
# misses journals are the study's own (same settings), so only the nominal cycles fly.
. /work/venv/bin/activate
cd /work/main
S=/work/studies-raw/paper_scale/study
E=/work/studies-raw/paper_scale/fp_ext
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard evaluate $S/test_ss --out $E/evaluate --predictor threshold:0.08 \
    --predictor threshold:0.1 --predictor threshold:0.12 --predictor threshold:0.14 \
    --predictor threshold:0.16 --fp-seeds 50000 --first-seed 1020000 --workers 2 --resume
echo "rc $?"; date -u +"end %FT%TZ"
