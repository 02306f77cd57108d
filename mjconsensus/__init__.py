"""mjconsensus: consensus of high-order integrator agents under switching directed topology.

The numerical core (graphs, schedules, gains, protocols, reference simulations) is pure
numpy/scipy; the MuJoCo demo, recording and plotting live in their own modules.
"""

from ._gl import ensure_headless_gl as _ensure_headless_gl

# Headless by default (EGL, or OSMesa where EGL is missing). mujoco and dm_control choose
# their OpenGL backend when first imported, so this runs before any submodule imports them;
# set MUJOCO_GL yourself (e.g. glfw) to override.
_ensure_headless_gl()

__version__ = "0.1.0"
