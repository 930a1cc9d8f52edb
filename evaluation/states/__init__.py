"""sPoA beyond the initial fires: states sampled mid-fire, their sPoA with intervals, one episode's timeline, and what a state looks like to the predictor."""
