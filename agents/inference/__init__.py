"""Joint policies for inference: the weights-only format, trained MLP actors, baselines, export."""
