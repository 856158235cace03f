"""Step A, upset generation: subset simulation, Monte Carlo campaigns and their CCDFs."""
