"""Simulation (layer 3): the engines that turn a scenario into a trajectory.

- :mod:`~mjconsensus.simulation.trajectory`: the result every output is drawn from.
- :mod:`~mjconsensus.simulation.reference`: exact reference simulations (no MuJoCo).
- :mod:`~mjconsensus.simulation.arm_files`: one arm's MJCF file: roles, parameters read from the compiled arm.
- :mod:`~mjconsensus.simulation.world_spec`: the world of N arms composed with MjSpec.
- :mod:`~mjconsensus.simulation.world_rewrite`: a compiled world rewritten for other arms.
- :mod:`~mjconsensus.simulation.pymjcf_reference`: the same world through PyMJCF (the tests' reference).
- :mod:`~mjconsensus.simulation.arms_world`: :class:`ArmsWorld`, the compiled world bound by element names.
- :mod:`~mjconsensus.simulation.control_plan`: what both controllers read of a robot scenario, and its random draws.
- :mod:`~mjconsensus.simulation.controller`: the readable controller (the Python control callback).
- :mod:`~mjconsensus.simulation.native`: the same controller compiled to C.
- :mod:`~mjconsensus.simulation.mujoco_engine`: the controlled MuJoCo run (either controller).
- :mod:`~mjconsensus.simulation.memory`: the memory a run needs, estimated before it starts.
- :mod:`~mjconsensus.simulation.request`: a run request, every rule of a run checked once.
- :mod:`~mjconsensus.simulation.runner`: :func:`run`, one entry point for both engines.
"""
