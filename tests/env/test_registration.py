"""Gymnasium's ids are registered without ``import mjconsensus`` importing MuJoCo or Gymnasium."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _probe(code: str, env: dict[str, str] | None = None) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT)} if env is None else env,
    )
    return done.stdout.split()


def test_import_mjconsensus_registers_the_ids_once_gymnasium_is_imported_and_stays_light():
    code = (
        "import sys\nimport mjconsensus as mc\n"
        "print('light' if not {'mujoco', 'gymnasium', 'dm_control', 'pettingzoo'} & set(sys.modules) else 'heavy')\n"
        "mc.env\nprint('light' if 'mujoco' not in sys.modules else 'heavy')\n"
        "import gymnasium\nprint(*sorted(k for k in gymnasium.registry if k.startswith('mjconsensus/')))\n"
        "print('light' if 'mujoco' not in sys.modules else 'heavy')\n"
    )
    assert _probe(code) == ["light", "light", "mjconsensus/Example1-v0", "light"]


def test_gymnasium_imported_first_then_mjconsensus_registers_at_once():
    code = "import gymnasium\nimport mjconsensus\nprint('mjconsensus/Example1-v0' in gymnasium.registry)\n"
    assert _probe(code) == ["True"]


@pytest.mark.slow
def test_gymnasium_alone_knows_no_id_and_makes_one_named_with_its_module():
    """Gymnasium 1.x loads no plugins: alone it does not know the ids (the probe can fail: an
    entry point or a registration at Gymnasium's import would show here), and
    ``make("mjconsensus:<id>")`` imports mjconsensus first, which registers them."""
    code = (
        "import sys, gymnasium\nprint('mjconsensus/Example1-v0' in gymnasium.registry)\n"
        "env = gymnasium.make('mjconsensus:mjconsensus/Example1-v0', duration=0.05)\n"
        "obs, info = env.reset(seed=1)\nprint(sorted(obs)[0], 'mjconsensus/Example1-v0' in gymnasium.registry)\n"
    )
    found = _probe(code, dict(os.environ, PYTHONPATH=str(ROOT)))  # PATH and all: the episode compiles the controller
    assert found[0] == "False" and found[2] == "True", found
