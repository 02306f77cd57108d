"""Studies (layer 5): many runs that answer one question.

- :mod:`~mjconsensus.studies.bench`: what the controller costs beside raw MuJoCo physics.
- :mod:`~mjconsensus.studies.compare`: MuJoCo against the exact reference, per integrator and time step.
"""
