"""The summary's times are those of the steps, without the float noise of k * dt."""

from __future__ import annotations

import json

import pytest

import mjconsensus as mc
from mjconsensus.outputs.summary import json_safe, summary


@pytest.mark.parametrize("duration", [0.688, 0.7])  # 688 * 0.001 = 0.6880000000000001 in floating point
def test_time_reached_is_the_step_s_time(duration):
    res = mc.run(mc.load("example1", duration=duration), engine="reference")
    s = summary(res)
    assert float(res.trajectory.times[-1]) != duration  # what the steps add up to
    assert s["time_reached"] == duration and s["steps"] == round(duration / s["dt"])
    assert f'"time_reached": {duration}' in json.dumps(json_safe(s))
