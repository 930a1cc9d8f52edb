"""The price-of-anarchy maths: sPoA, ePoA, dPoA and their intervals, which evaluations pair, and the ``spoa`` command."""
