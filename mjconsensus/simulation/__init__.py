"""Simulation (layer 3): the engines that turn a scenario into a trajectory.

- :mod:`~mjconsensus.simulation.trajectory`: the result every output is drawn from.
- :mod:`~mjconsensus.simulation.reference`: exact reference simulations (no MuJoCo).
- :mod:`~mjconsensus.simulation.arms_world`: the MuJoCo world of N flexible-joint arms (PyMJCF).
- :mod:`~mjconsensus.simulation.mujoco_engine`: the controlled MuJoCo run and the Python controller.
- :mod:`~mjconsensus.simulation.native`: the same controller compiled to C.
- :mod:`~mjconsensus.simulation.memory`: the memory a run needs, estimated before it starts.
- :mod:`~mjconsensus.simulation.runner`: :func:`run`, one entry point for both engines.
"""
