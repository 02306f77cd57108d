"""Choose MuJoCo's OpenGL backend for headless use, before mujoco is imported."""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["ensure_headless_gl", "check_gl_choice", "has_display", "GL_CHOICES", "GLChoiceError"]

# What MUJOCO_GL may say: the values both dm_control (dm_control/_render/constants.py, exact
# spelling) and mujoco (rendering/classic/gl_context.py, any case) accept; the first three are backends.
GL_CHOICES = (
    "egl",
    "osmesa",
    "glfw",
    "on",
    "enable",
    "enabled",
    "true",
    "1",
    "off",
    "disable",
    "disabled",
    "false",
    "0",
)


class GLChoiceError(ValueError):
    """``MUJOCO_GL`` holds a value MuJoCo or dm_control would reject when imported."""


def check_gl_choice() -> None:
    """Raise :class:`GLChoiceError` (one line) if ``MUJOCO_GL`` is set to a value MuJoCo rejects.

    mujoco and dm_control check the variable when they are imported and raise a
    ``RuntimeError`` from deep inside the import; this says the same before that, and how to fix it.
    """
    value = os.environ.get("MUJOCO_GL")
    if value is None or value in GL_CHOICES or value == "":
        return
    raise GLChoiceError(
        f"environment variable MUJOCO_GL={value!r} is not a value MuJoCo accepts: expected egl (GPU or Mesa, "
        "headless), osmesa (software, headless) or glfw (a window), or off to turn rendering off; "
        "or leave it unset to let mjconsensus choose"
    )


def _loadable(*names: str) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def has_display() -> bool:
    """Whether GLFW has a window system: X11's ``DISPLAY`` or ``WAYLAND_DISPLAY`` (always on macOS, Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def ensure_headless_gl() -> str:
    """Set ``MUJOCO_GL`` to a headless backend unless it is set already; return its value.

    EGL where ``libEGL`` loads, else OSMesa (software) where ``libOSMesa`` loads, else EGL
    (whose error message then says what is missing). Once ``mujoco`` is imported it has read
    the variable (and, unset, chosen GLFW for ``mujoco.Renderer``): then it is set only where
    there is no display, for what reads it later, dm_control (which, unset, would initialise
    GLFW when imported and warn "DISPLAY missing") and worker processes.
    """
    if "MUJOCO_GL" not in os.environ and ("mujoco" not in sys.modules or not has_display()):
        if _loadable("libEGL.so.1", "libEGL.so"):
            os.environ["MUJOCO_GL"] = "egl"
        elif _loadable("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
            os.environ["MUJOCO_GL"] = "osmesa"
        else:
            os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "")
