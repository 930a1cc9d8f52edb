"""The Monte Carlo engine (Algorithm 1): episodes in the batched simulator, evaluation folders on disk, what a policy names, replays, Hoeffding's episode counts, and the ``evaluate`` command."""
