"""mjconsensus: consensus of high-order integrator agents under switching directed topology.

The numerical core (graphs, schedules, gains, protocols, reference simulations) is pure
numpy/scipy; the MuJoCo demo, recording and plotting live in their own modules.
"""

import os as _os

# Headless by default. mujoco and dm_control choose their OpenGL backend when first
# imported, so this must happen before any submodule imports them; set MUJOCO_GL yourself
# (e.g. osmesa, glfw) to override.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
