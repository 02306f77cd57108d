"""Outputs (layer 4): everything made from a finished run; nothing is simulated again.

- :mod:`~mjconsensus.outputs.registry`: the outputs a run can write, one entry each; checks and writes a plan.
- :mod:`~mjconsensus.outputs.summary`: the typed summary (what the command prints and writes as JSON).
- :mod:`~mjconsensus.outputs.trajectory_file`: the trajectory as a table (Parquet, .npz, CSV).
- :mod:`~mjconsensus.outputs.recording`: the rerun recording (the only module that imports rerun).
- :mod:`~mjconsensus.outputs.live`: the recording streamed to rerun viewers while a run goes.
- :mod:`~mjconsensus.outputs.viewer`: the ``rerun`` program: found, and its desktop viewer started.
- :mod:`~mjconsensus.outputs.scene3d`: what a 3D view needs: geometry and body poses.
- :mod:`~mjconsensus.outputs.video`: offscreen frames and MP4 files.
- :mod:`~mjconsensus.outputs.figures`: the paper-style figures (matplotlib).
- :mod:`~mjconsensus.outputs.paths`: the checks made on output paths before a run.
- :mod:`~mjconsensus.outputs.writers`: one writer per output, from a run result.
"""
