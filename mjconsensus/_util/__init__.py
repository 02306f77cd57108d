"""Private helpers every layer may use (layer 0): they import nothing else of the package.

- :mod:`~mjconsensus._util.signals`: Ctrl-C as a flag the simulation loops poll.
- :mod:`~mjconsensus._util.gl`: the headless OpenGL backend, chosen before mujoco is imported.
- :mod:`~mjconsensus._util.quiet`: rerun's log lines kept off stderr.
- :mod:`~mjconsensus._util.files`: small file-system helpers.
- :mod:`~mjconsensus._util.progress`: a progress bar on a terminal.
"""
