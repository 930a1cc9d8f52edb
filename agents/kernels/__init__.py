"""CPU speed layers behind the networks (see README.md here): each is exact or opt-in, and
measured by a benchmark in ``benchmarks/``."""
