"""Gymnasium's ids are registered without ``import mjconsensus`` importing MuJoCo or Gymnasium."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _probe(code: str) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT)},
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


def test_gymnasium_alone_knows_the_ids_only_through_the_installed_plugin_entry_point():
    """The probe can fail: from a source tree that is not installed, Gymnasium alone does not know
    the ids; installed (as .ci/run installs it), the ``gymnasium.envs`` entry point registers them."""
    from importlib.metadata import entry_points

    installed = any(ep.value.startswith("mjconsensus.") for ep in entry_points(group="gymnasium.envs"))
    found = _probe("import gymnasium\nprint('mjconsensus/Example1-v0' in gymnasium.registry)\n")
    assert found == [str(installed)]
