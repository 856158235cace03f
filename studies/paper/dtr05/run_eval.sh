#!/usr/bin/env bash
# Step C for the SVM retrained with Delta T_r = 0.5 s (model/ by run.sh): the test study's
# 1194 ruptures and 3000 nominal cycles (seeds 1 000 000 ..) with it in the loop, the baseline's
# misses journal copied from the study (same settings). Beside fp_ext on the same 2 cores.
. /work/venv/bin/activate
cd /work/main
S=/work/studies-raw/paper_scale/study
D=/work/studies-raw/paper_scale/dtr05
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard evaluate $S/test_ss --out $D/evaluate --predictor svm:$D/model --fp-seeds 3000 --workers 2 --resume
echo "rc $?"; date -u +"end %FT%TZ"
