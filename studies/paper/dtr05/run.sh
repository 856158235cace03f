#!/usr/bin/env bash
# The paper-scale SVM retrained with Delta T_r = 0.5 s instead of the paper's 0.2 s, on the
# training study's runs; everything else as the pipeline's training stage (5 s windows 6 s
# apart, 500 Nystroem components). Then run_eval.sh flies it against the test study.
. /work/venv/bin/activate
cd /work/main
S=/work/studies-raw/paper_scale/study
D=/work/studies-raw/paper_scale/dtr05
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard train $S/train_ss --out $D/model --window 5 --window-shift 6 \
    --reaction-shift 0.5 --components 500
echo "rc $?"; date -u +"end %FT%TZ"
