"""The policy networks SB3 trains: the paper's MLP (one-hot first layer) and the torus CNN."""
