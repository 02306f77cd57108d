"""mjconsensus: consensus of high-order integrator agents under switching directed topology.

The numerical core (graphs, schedules, gains, protocols, reference simulations) is pure
numpy/scipy; the MuJoCo demo, recording and plotting live in their own modules.
"""

__version__ = "0.1.0"
