"""A base scenario that scales with N and sweep files over it, for the sweep tests."""

from __future__ import annotations

from pathlib import Path

# Robot arms whose graphs (a random family) and initial state (random, seeded) follow agent.count.
ARMS = """\
duration = 0.5
dt = 0.001

[agent]
kind = "robot"
count = 6
mass = 1.5
gravity = 9.8
rotor_inertia = 3.2
link_inertia = 1.0
com_length = 0.8
stiffness = 2.5

[gains]
a = [1.0, 3.0, 3.0]

[[graphs]]
generate = "random"
edges_per_agent = 2
split = 3
seed = 5

[schedule]
kind = "periodic"
dwell = 0.1

[initial]
seed = 1
range = [-1.0, 1.0]
q_link = "random"
q_rotor = "random"
"""

# 2 engines x 2 agent counts x 2 masses x 3 draws of the initial state = 24 cases.
BOTH_ENGINES = """\
base = "arms.toml"
[set]
duration = 1.0
[grid]
engine = ["reference", "mujoco"]
"agent.count" = [3, 6]
agent.mass = [1.2, 1.5]
[random]
count = 3
seed = 11
"initial.seed" = { integers = [0, 1000] }
"""


def mujoco_cases(n: int, duration: float) -> str:
    """``n`` MuJoCo cases of ``duration`` s, alike in cost (the dwell time varies)."""
    dwells = ", ".join(f"{0.05 + 0.01 * k:.2f}" for k in range(n))
    return f'base = "arms.toml"\n[set]\nduration = {duration!r}\nengine = "mujoco"\n[grid]\n"schedule.dwell" = [{dwells}]\n'


def write_sweep(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    """``text`` as ``folder/name`` beside the base scenario ``arms.toml``."""
    (folder / "arms.toml").write_text(ARMS)
    path = folder / name
    path.write_text(text)
    return path
