"""Studies (layer 5): many runs that answer one question.

- :mod:`~mjconsensus.studies.bench`: what the controller costs beside raw MuJoCo physics.
- :mod:`~mjconsensus.studies.compare`: MuJoCo against the exact reference, per integrator and time step.
- :mod:`~mjconsensus.studies.sweep`: sweep files expanded into validated cases.
- :mod:`~mjconsensus.studies.sweep_run`: running them on Dask into a Parquet table that survives failures.
- :mod:`~mjconsensus.studies.sweep_report`: a figure and a Markdown table from that table.
- :mod:`~mjconsensus.studies.sweep_bench`: what a sweep costs beside its simulations.
"""
