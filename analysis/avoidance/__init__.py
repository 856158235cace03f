"""Step C, upset avoidance: predictors flown in the loop, the loss model, the ranking.

The evaluation's defaults live here, where the command line reads them without importing
the evaluation itself.
"""

PAPER_MARGINS = (0.08, 0.10, 0.12, 0.14, 0.16)
"""The paper's threshold predictors F_t,set + 8 .. 16 %."""
NOMINAL_FIRST_SEED = 1_000_000
"""First seed of the nominal false-alarm cycles: far from the studies' seeds 0, 1, ..."""
FP_SEEDS = 200
"""Nominal cycles flown for the false alarms by default (the paper: 2e4)."""
