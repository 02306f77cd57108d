"""Outputs (layer 4): everything made from a finished run; nothing is simulated again.

- :mod:`~mjconsensus.outputs.summary`: the summary dict (the command's JSON).
- :mod:`~mjconsensus.outputs.recording`: the rerun recording (the only module that imports rerun).
- :mod:`~mjconsensus.outputs.live`: the recording streamed to rerun viewers while a run goes.
- :mod:`~mjconsensus.outputs.viewer`: the ``rerun`` program: found, and its desktop viewer started.
- :mod:`~mjconsensus.outputs.scene3d`: what a 3D view needs: geometry and body poses.
- :mod:`~mjconsensus.outputs.video`: offscreen frames and MP4 files.
- :mod:`~mjconsensus.outputs.figures`: the paper-style figures (matplotlib).
- :mod:`~mjconsensus.outputs.paths`: output paths and the checks made before a run.
- :mod:`~mjconsensus.outputs.writers`: one writer per output, from a run result.
"""
