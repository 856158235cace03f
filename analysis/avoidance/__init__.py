"""Step C, upset avoidance: predictors flown in the loop, the loss model, the ranking."""
