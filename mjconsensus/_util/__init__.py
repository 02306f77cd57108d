"""Private helpers every layer may use (layer 0): they import nothing else of the package.

- :mod:`~mjconsensus._util.signals`: Ctrl-C, SIGTERM and SIGHUP as a flag the long loops poll.
- :mod:`~mjconsensus._util.files`: outputs written whole or not at all, streams and reads with a bound.
- :mod:`~mjconsensus._util.streams`: the command's stdout and stderr, safe to fail.
- :mod:`~mjconsensus._util.sysmem`: how much memory this process may use.
- :mod:`~mjconsensus._util.gl`: the headless OpenGL backend, chosen before mujoco is imported.
- :mod:`~mjconsensus._util.progress`: a progress bar on a terminal.
- :mod:`~mjconsensus._util.quiet`: rerun's log lines kept off stderr.
- :mod:`~mjconsensus._util.processes`: stopping a child process and what it started.
"""
