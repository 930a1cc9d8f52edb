"""The main job: one command from a scenario name to an sPoA report."""
