"""Learners for the wildfire game: SB3 reductions (shared, separate, central), training, baselines."""
