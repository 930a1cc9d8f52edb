"""SB3 VecEnvs over the game: the fast batched path and the SuperSuit path over the PettingZoo env."""
