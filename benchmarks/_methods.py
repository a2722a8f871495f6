"""Solver options of the methods the benchmarks compare the default against.

``EARLIER``: the earlier, approximate integration of the two-exponent law, in the
physical chart with the exit hysteresis 1e-10 rad (its events decided by the
integration error; docs/hybrid.md, "Coordinates"), kept reachable for comparisons.
"""
EARLIER: dict = {"coordinates": "physical", "hysteresis": 1e-10}
