"""The learned sPoA predictor: its data and baselines, its network and files, its metrics, and the ``predictor fit|predict`` command."""
