"""mjconsensus: consensus of high-order integrator agents under switching directed topology.

The public API, for headless scripts::

    import mjconsensus as mc

    sc = mc.load("example1", duration=30)       # a shipped name or a scenario .toml path
    res = mc.run(sc)                            # MuJoCo for robot arms, the exact reference otherwise
    print(mc.summary(res)["spread_q_link"])
    mc.write_figure(res, "out/example1.png")
    mc.write_recording(res, "out/example1.rrd")
    mc.write_trajectory(res, "out/example1.parquet")  # or .npz, .csv: a row per sample and arm
    mc.run_sweep(mc.load_sweep("examples/sweeps/gains_dwell.toml"), "out/gains.parquet")  # on Dask

The package is layered (docs/architecture.md); each folder imports only those below it:
``theory`` (graphs, schedules, gains, protocols, theorem conditions: numpy and scipy only),
``scenarios`` (dataclasses, the scenario-file loader and writer, the shipped files),
``simulation`` (the exact reference, the MuJoCo world and controllers, the runner),
``env`` (the arms as dm_env, Gymnasium and PettingZoo environments: ``mc.env.load``),
``outputs`` (summary, recording, figures, video, output paths), ``studies`` (benchmarks) and
``cli`` (the ``mjconsensus`` command). Names are imported on first use, so ``import
mjconsensus`` does not import MuJoCo, rerun or matplotlib.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mjconsensus._util.gl import ensure_headless_gl as _ensure_headless_gl
from mjconsensus._util.quiet import quiet_rerun_log as _quiet_rerun_log
from mjconsensus.env.registration import register_when_gymnasium_is_imported as _register_when_gymnasium_is_imported
from mjconsensus.scenarios import arm_models as _arm_models

# Headless by default (EGL, or OSMesa where EGL is missing). mujoco and dm_control choose
# their OpenGL backend when first imported, so this runs before any submodule imports them;
# set MUJOCO_GL yourself (e.g. glfw) to override.
_ensure_headless_gl()
# rerun's log lines off stderr (the package says in one line what went wrong); RUST_LOG=warn shows them.
_quiet_rerun_log()
# Gymnasium's ids (mjconsensus/Example1-v0, ...) once Gymnasium is imported; Gymnasium is not imported here.
_register_when_gymnasium_is_imported()

__version__ = "0.2.0"


def _read_arm_model(path: Path, gravity: float) -> Any:
    """Read an arm's MJCF file for the scenario loader ([agent] model): the simulation layer compiles it."""
    from mjconsensus.simulation.arm_files import read_arm

    return read_arm(path, gravity)


# The scenario layer does not import MuJoCo; the package gives its loader the reader of arm files.
_arm_models.install_reader(_read_arm_model)

# public name -> the module that defines it
_EXPORTS = {
    # scenarios
    "load": "mjconsensus.scenarios.loader",
    "loads": "mjconsensus.scenarios.loader",
    "dumps": "mjconsensus.scenarios.writer",
    "shipped": "mjconsensus.scenarios.loader",
    "ScenarioError": "mjconsensus.scenarios.fields",
    "UnknownScenarioError": "mjconsensus.scenarios.fields",
    "Scenario": "mjconsensus.scenarios.types",
    "RobotScenario": "mjconsensus.scenarios.types",
    "ChainScenario": "mjconsensus.scenarios.types",
    "LTIScenario": "mjconsensus.scenarios.types",
    "DiscreteScenario": "mjconsensus.scenarios.types",
    "Sensing": "mjconsensus.scenarios.robot_effects",
    "ControllerTiming": "mjconsensus.scenarios.robot_effects",
    "Network": "mjconsensus.scenarios.robot_effects",
    "Plant": "mjconsensus.scenarios.robot_effects",
    "check_conditions": "mjconsensus.scenarios.conditions",
    "ConditionFailure": "mjconsensus.scenarios.conditions",
    "theorem_for": "mjconsensus.scenarios.conditions",
    "example1": "mjconsensus.scenarios.examples",
    "example2": "mjconsensus.scenarios.examples",
    "example3": "mjconsensus.scenarios.examples",
    # theory
    "Digraph": "mjconsensus.theory.graphs",
    "PeriodicSchedule": "mjconsensus.theory.schedules",
    "ExplicitSchedule": "mjconsensus.theory.schedules",
    "RandomSchedule": "mjconsensus.theory.schedules",
    "UJQSCReport": "mjconsensus.theory.schedules",
    "TopologyReport": "mjconsensus.theory.topology",
    "check_ujqsc": "mjconsensus.theory.schedules",
    "ChainGains": "mjconsensus.theory.gains",
    "DiscreteGains": "mjconsensus.theory.gains",
    "RobotParams": "mjconsensus.theory.robot",
    # simulation
    "run": "mjconsensus.simulation.runner",
    "RunResult": "mjconsensus.simulation.runner",
    "ConditionsNotMet": "mjconsensus.simulation.runner",
    "Trajectory": "mjconsensus.simulation.trajectory",
    "Controller": "mjconsensus.simulation.interface",
    "Observation": "mjconsensus.simulation.interface",
    "Inbox": "mjconsensus.simulation.interface",
    "RunInfo": "mjconsensus.simulation.interface",
    "controllers": "mjconsensus.simulation.controllers",  # a module: the built-in protocols in Python
    # outputs
    "summary": "mjconsensus.outputs.summary",
    "RunSummary": "mjconsensus.outputs.summary",
    "write_trajectory": "mjconsensus.outputs.writers",
    "write_summary": "mjconsensus.outputs.writers",
    "write_recording": "mjconsensus.outputs.writers",
    "write_figure": "mjconsensus.outputs.writers",
    "write_video": "mjconsensus.outputs.writers",
    "render_video": "mjconsensus.outputs.writers",
    # studies
    "load_sweep": "mjconsensus.studies.sweep",
    "run_sweep": "mjconsensus.studies.sweep_run",
    "read_results": "mjconsensus.studies.sweep_run",
    "load_sweep_table": "mjconsensus.studies.sweep_report",
    "sweep_figure": "mjconsensus.studies.sweep_report",
    "agreement_markdown": "mjconsensus.studies.sweep_report",
}

_MODULES = {"controllers"}  # public names that are modules

__all__ = [
    "__version__",
    "topology",
    "env",
    "load",
    "loads",
    "dumps",
    "shipped",
    "ScenarioError",
    "UnknownScenarioError",
    "Scenario",
    "RobotScenario",
    "ChainScenario",
    "LTIScenario",
    "DiscreteScenario",
    "Sensing",
    "ControllerTiming",
    "Network",
    "Plant",
    "check_conditions",
    "ConditionFailure",
    "theorem_for",
    "example1",
    "example2",
    "example3",
    "Digraph",
    "PeriodicSchedule",
    "ExplicitSchedule",
    "RandomSchedule",
    "UJQSCReport",
    "TopologyReport",
    "check_ujqsc",
    "ChainGains",
    "DiscreteGains",
    "RobotParams",
    "run",
    "RunResult",
    "ConditionsNotMet",
    "Trajectory",
    "Controller",
    "Observation",
    "Inbox",
    "RunInfo",
    "controllers",
    "summary",
    "RunSummary",
    "write_summary",
    "write_trajectory",
    "write_recording",
    "write_figure",
    "write_video",
    "render_video",
    "load_sweep",
    "run_sweep",
    "read_results",
    "load_sweep_table",
    "sweep_figure",
    "agreement_markdown",
]


def topology(scenario: Scenario | str | Path) -> TopologyReport:
    """The UJQSC verdict of a scenario's switching graphs; ``print()`` shows what ``mjconsensus topology`` prints.

    ``scenario``: a scenario object, a shipped name or the path of a scenario file (loaded as
    :func:`load` does, with ``allow_unproven=True``: the verdict is what is asked for). Exact for
    a periodic schedule; an explicit or random one is checked over the scenario's duration.
    Printed, the report numbers agents and graphs from 1, as the command line and the scenario
    files do; its attributes ``union_roots`` and ``used_graphs`` number them from 0, as Python
    does (agent ``r`` printed is ``r - 1`` there), and ``as_dict()`` gives them 1-based (``*_paper``).
    """
    from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario
    from mjconsensus.theory.topology import topology_report

    if isinstance(scenario, (str, Path)):
        from mjconsensus.scenarios.loader import load

        scenario = load(scenario, allow_unproven=True)
    elif not isinstance(scenario, (RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(
            "topology(): scenario must be a scenario object (mc.load, mc.example1, ...), a shipped name or the "
            f"path of a scenario file; got {type(scenario).__name__}"
        )
    return topology_report(
        scenario.schedule,
        horizon=float(scenario.duration),
        scenario=scenario.name,
        discrete=scenario.kind == "discrete",
    )


def __getattr__(name: str) -> Any:
    if name == "env":  # the environments' package (mc.env.load, ...), itself lazy
        return importlib.import_module("mjconsensus.env")
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mjconsensus' has no attribute {name!r}")
    value = importlib.import_module(module)
    if name not in _MODULES:  # a name in the module, not the module itself
        value = getattr(value, name)
    globals()[name] = value  # the next access is a plain lookup
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from mjconsensus import env
    from mjconsensus.outputs.summary import RunSummary, summary
    from mjconsensus.outputs.writers import (
        render_video,
        write_figure,
        write_recording,
        write_summary,
        write_trajectory,
        write_video,
    )
    from mjconsensus.scenarios.conditions import ConditionFailure, check_conditions, theorem_for
    from mjconsensus.scenarios.examples import example1, example2, example3
    from mjconsensus.scenarios.fields import ScenarioError, UnknownScenarioError
    from mjconsensus.scenarios.loader import load, loads, shipped
    from mjconsensus.scenarios.robot_effects import ControllerTiming, Network, Plant, Sensing
    from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
    from mjconsensus.scenarios.writer import dumps
    from mjconsensus.simulation import controllers
    from mjconsensus.simulation.interface import Controller, Inbox, Observation, RunInfo
    from mjconsensus.simulation.runner import ConditionsNotMet, RunResult, run
    from mjconsensus.simulation.trajectory import Trajectory
    from mjconsensus.studies.sweep import load_sweep
    from mjconsensus.studies.sweep_report import agreement_markdown, load_sweep_table, sweep_figure
    from mjconsensus.studies.sweep_run import read_results, run_sweep
    from mjconsensus.theory.gains import ChainGains, DiscreteGains
    from mjconsensus.theory.graphs import Digraph
    from mjconsensus.theory.robot import RobotParams
    from mjconsensus.theory.schedules import (
        ExplicitSchedule,
        PeriodicSchedule,
        RandomSchedule,
        UJQSCReport,
        check_ujqsc,
    )
    from mjconsensus.theory.topology import TopologyReport
