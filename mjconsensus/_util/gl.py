"""Choose MuJoCo's OpenGL backend for headless use, before mujoco is imported."""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["ensure_headless_gl"]


def _loadable(*names: str) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def ensure_headless_gl() -> str:
    """Set ``MUJOCO_GL`` to a headless backend unless it is set already; return its value.

    EGL where ``libEGL`` loads, else OSMesa (software) where ``libOSMesa`` loads, else EGL
    (whose error message then says what is missing). Too late once ``mujoco`` is imported
    (it has read the variable): then nothing changes.
    """
    if "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
        if _loadable("libEGL.so.1", "libEGL.so"):
            os.environ["MUJOCO_GL"] = "egl"
        elif _loadable("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
            os.environ["MUJOCO_GL"] = "osmesa"
        else:
            os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "")
