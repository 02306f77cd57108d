# Choose a headless OpenGL backend (EGL, else OSMesa) before any test module imports mujoco.
from mjconsensus._util.gl import ensure_headless_gl

ensure_headless_gl()
