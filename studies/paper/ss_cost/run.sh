#!/usr/bin/env bash
# A subset simulation of the paper study flown again with compiled steps and the as_completed
# executor, into a fresh folder: its wall time alone; compare.py then checks that every run
# is the same. STUDY: "test" (the test study, seed 11, no data kept; the default) or "train"
# (the training study, seed 10, every run's data kept).
# Usage: bash studies/paper/ss_cost/run.sh [RAW] [STUDY]  (RAW: the paper study's raw folder's
# parent)
set -euo pipefail
RAW=${1:-/work/studies-raw/paper_scale}
STUDY=${2:-test}
case $STUDY in
    test) seed=11; keep=none ;;
    train) seed=10; keep=all ;;
    *) echo "STUDY is test or train, not $STUDY" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/../../.."
date -u +"start %FT%TZ"
/usr/bin/time -v kiteguard ss paper --out "$RAW/ss_cost/${STUDY}_ss" --seed $seed \
    --n-per-level 3300 --max-levels 12 --keep-csv $keep \
    --set 'upset={"signal": "tether_winch.force_kite", "above": 2000.0}' \
    --set components.controller.parameters.omega_0r=0.05 --workers 2 --resume
echo "rc $?"; date -u +"end %FT%TZ"
