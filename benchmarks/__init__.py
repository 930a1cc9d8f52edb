"""Benchmarks of the simulator, training and evaluation; ``benchmarks.results`` records their figures."""
