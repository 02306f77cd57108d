"""The helpers that turn a skip into a failure where .ci/run says the thing is present."""

import ci_requirements
import pytest

from mjconsensus.simulation import native


def test_needs_native_skips_without_the_compiler_and_fails_where_ci_requires_it(monkeypatch):
    monkeypatch.setattr(native, "native_available", lambda: (False, "no C compiler: 'cc' is not on PATH"))
    monkeypatch.delenv("MJCONSENSUS_REQUIRE_NATIVE", raising=False)
    with pytest.raises(pytest.skip.Exception, match="not on PATH"):
        ci_requirements.require_native()
    monkeypatch.setenv("MJCONSENSUS_REQUIRE_NATIVE", "1")
    with pytest.raises(pytest.fail.Exception, match="MJCONSENSUS_REQUIRE_NATIVE is set.*not on PATH"):
        ci_requirements.require_native()


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_a_gl_skip_fails_only_where_ci_requires_the_backend_in_use(monkeypatch, backend):
    error = RuntimeError("Failed to create an OpenGL context")
    other = {"egl": "OSMESA", "osmesa": "EGL"}[backend]
    monkeypatch.setenv("MUJOCO_GL", backend)
    monkeypatch.delenv(f"MJCONSENSUS_REQUIRE_{backend.upper()}", raising=False)
    monkeypatch.setenv(f"MJCONSENSUS_REQUIRE_{other}", "1")  # another backend's requirement: still a skip
    with pytest.raises(pytest.skip.Exception):
        ci_requirements.skip_without_gl(error)
    monkeypatch.setenv(f"MJCONSENSUS_REQUIRE_{backend.upper()}", "1")
    with pytest.raises(pytest.fail.Exception, match=f"MUJOCO_GL={backend}"):
        ci_requirements.skip_without_gl(error)
