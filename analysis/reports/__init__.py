"""Reports: a run's figures, a study's HTML report, the rupture mechanism, the trade-off."""
