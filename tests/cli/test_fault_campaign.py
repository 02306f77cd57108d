"""The fault campaign of issue 22 on the newer surfaces (sweep files, sweep-report, robot sections,
live viewing, the Python API), one class after another: no crash, nothing destroyed, no traceback,
no hang, bad input refused, memory checked before work, clear messages (docs/promises.md).

Each case runs the real command (or a real Python process using the API) and checks the
documented exit status and its one line; a hang case is bounded by the time the promise allows,
with generous slack, since the machine may be loaded.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mjconsensus as mc
from mjconsensus.scenarios.fields import ScenarioError
from mjconsensus.scenarios.robot_effects import MAX_STEPS_PER_SAMPLE, steps_per_sample

ROOT = Path(__file__).resolve().parents[2]


def _env(**extra: str) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **extra)


def _cli(tmp_path: Path, *argv: str, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "mjconsensus", *argv]
    return subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=timeout, **kwargs)


def _py(tmp_path: Path, code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", code]
    return subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=timeout)


def _one_line(stderr: str, *words: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# --- (1) crash: a sample period that overflows the compiled controller's counter ------------------


def _robot_file(tmp_path: Path, rate_hz: str) -> Path:
    text = (ROOT / "examples" / "robots" / "realistic_arm.toml").read_text()
    text = text.replace("rate_hz = 1000.0", f"rate_hz = {rate_hz}", 1)
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("rate", ["1e-300", "1e-12", "1e-6"])
def test_tiny_controller_rate_is_refused_not_a_sigfpe(tmp_path, rate):
    path = _robot_file(tmp_path, rate)
    res = _cli(tmp_path, "run", str(path), "--duration", "1", "--summary", "s.json")
    assert res.returncode == 2, (res.returncode, res.stderr)  # was -8 / 136 (SIGFPE), nothing written
    _one_line(res.stderr, "controller.rate_hz", "expected a sample period")
    assert not (tmp_path / "s.json").exists()
    api = _py(
        tmp_path,
        f"import mjconsensus as mc\ntry:\n mc.run(mc.load({str(path)!r}, duration=1))\nexcept mc.ScenarioError as e:\n print(e)",
    )
    assert api.returncode == 0 and "controller.rate_hz" in api.stdout, (api.returncode, api.stderr)


@settings(max_examples=60, deadline=None)
@given(rate=st.floats(min_value=1e-300, max_value=1e3, allow_subnormal=False), dwell=st.sampled_from([0.1, 1.0, 7.0]))
def test_an_accepted_rate_samples_within_the_dwell_and_fits_the_counter(rate, dwell):
    try:
        sc = mc.load("example1", fields={"controller.rate_hz": rate, "schedule.dwell": dwell})
    except ScenarioError as e:
        assert "controller.rate_hz" in str(e) and "\n" not in str(e)
        return
    period = steps_per_sample(sc.controller, sc.dt)
    assert 1 <= period <= MAX_STEPS_PER_SAMPLE
    assert period <= round(dwell / sc.dt) and round(dwell / sc.dt) % period == 0
