"""Tests that need something the machine may lack: skipped where it is missing, failed where CI requires it.

``.ci/run`` sets these where it has installed or found what they need, so that a test which
could run there fails instead of being skipped silently:

- ``MJCONSENSUS_REQUIRE_NATIVE``: a C compiler is present, so the compiled controller must build.
- ``MJCONSENSUS_REQUIRE_EGL`` / ``MJCONSENSUS_REQUIRE_OSMESA``: that OpenGL backend renders here,
  so a video test running on it may not skip on "no OpenGL context".
"""

from __future__ import annotations

import os

import pytest

from mjconsensus.simulation import native

__all__ = ["needs_native", "require_native", "native_required", "skip_without_gl"]


def native_required() -> bool:
    """CI says the compiled controller must be available (a C compiler is present)."""
    return bool(os.environ.get("MJCONSENSUS_REQUIRE_NATIVE"))


def require_native() -> None:
    """Skip the calling test where the compiled controller cannot be built; fail instead if CI requires it."""
    available, why = native.native_available()
    if available:
        return
    if native_required():
        pytest.fail(f"MJCONSENSUS_REQUIRE_NATIVE is set, but the native controller is unavailable: {why}")
    pytest.skip(f"native controller unavailable: {why}")


# Marks a test that needs the compiled controller: the fixture (tests/conftest.py) calls require_native().
needs_native = pytest.mark.usefixtures("native_controller_required")


def skip_without_gl(error: RuntimeError) -> None:
    """A video test could not create an OpenGL context: skip it, or fail where CI says the backend in use
    (``MUJOCO_GL``, chosen by tests/conftest.py) renders here."""
    backend = os.environ.get("MUJOCO_GL", "").lower()
    variable = {"egl": "MJCONSENSUS_REQUIRE_EGL", "osmesa": "MJCONSENSUS_REQUIRE_OSMESA"}.get(backend)
    if variable is not None and os.environ.get(variable):
        pytest.fail(f"{variable} is set, but rendering with MUJOCO_GL={backend} failed: {error}")
    pytest.skip(str(error))
