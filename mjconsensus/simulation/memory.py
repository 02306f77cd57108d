"""How much memory a run needs, estimated before it starts, so that one that cannot fit is refused.

A run keeps its whole trajectory in memory, so what it needs grows with the number of samples
``T = steps + 1``. :func:`estimate_run_memory` adds up the large arrays the engines allocate,
by name, from their shapes (float64 and int64: 8 bytes a number):

- MuJoCo (:func:`~mjconsensus.mujoco_engine.simulate_mujoco`), per sample: ``qpos`` and
  ``qvel`` (2N each), the graph index, the controller's records (torque, u, measured angle:
  3N), then in ``_trajectory`` the four joint columns (4N), the states ``x`` (4N), the inputs
  and torques (N each) and the stacked joints (4N); with observers also ``act`` and the
  estimates (4N each), with inexact sensing the measured angles (N); plus the world itself
  (compiled model and data), about 0.3 MB an arm, and the controller's delay buffers, one slot
  per sample of delay (capped at the run's samples): the messages in flight (``K2 x`` of every
  agent and the graph that carried them, N + 1) and the torques in flight (torque and u, 2N).
- reference, continuous time (:func:`~mjconsensus.reference.simulate`), per sample: the
  closed-loop state (``dim = N m``, or ``2 N m`` with observers), a copy of it made while the
  inputs are computed graph by graph and the inputs (N); for robot arms, whose peak comes
  later, the state, the inputs, the joints (4N), the torques (N) and the temporaries of the
  torque formula (4N). Besides, per graph, the dense closed-loop matrix ``dim x dim`` that
  ``closed_loop_matrix`` builds and ``expm`` exponentiates: the exponential of each graph is
  kept, and ``expm`` works in about 8 matrices of that size.
- reference, robot arms with observers (an ODE, no matrices), per sample: the ODE's samples
  (8N), the states (4N), inputs and torques (N each) and the torque formula's temporaries (12N).
- reference, discrete time, per sample: states and estimates (N m each) and inputs (N).
- every run: the step segments of the schedule (Python tuples, about 300 bytes each) and the
  dense N x N Laplacians (two per graph at their peak); a video adds its frames (``H x W x 3``
  bytes each), rendered in memory before they are encoded.

The constants were measured here with ``tracemalloc`` (and the world's with the RSS); a test
checks that the estimate is within a factor 1.5 of what small runs really allocate. The
recording (``--rrd``), the plot and the summary are not counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjconsensus._util import sysmem
from mjconsensus.scenarios.robot_effects import run_delays
from mjconsensus.scenarios.types import RobotScenario, Scenario
from mjconsensus.theory.schedules import n_steps as schedule_steps

__all__ = [
    "MemoryEstimate",
    "estimate_run_memory",
    "video_frames_bytes",
    "physical_memory",
    "check_fits",
    "format_bytes",
]

NUMBER = 8  # bytes of a float64 or int64
WORLD_BYTES_PER_ARM = 300_000  # RSS growth of ArmsWorld.create (MjSpec): 0.29-0.30 MB an arm for 100..1000 arms
SEGMENT_BYTES = 300  # peak while step_segments builds its list (intervals and tuples), per segment
EXPM_WORK_MATRICES = 8  # scipy.linalg.expm's peak, in matrices of the input's size (measured 7-8)


@dataclass(frozen=True)
class MemoryEstimate:
    """Bytes a run needs, in named parts; ``samples x bytes_per_sample`` is the trajectory."""

    samples: int
    bytes_per_sample: int
    other: dict[str, int]  # what does not grow with the samples' count (or not only), by name

    @property
    def trajectory_bytes(self) -> int:
        return self.samples * self.bytes_per_sample

    @property
    def total(self) -> int:
        return self.trajectory_bytes + sum(self.other.values())


def estimate_run_memory(
    scenario: Scenario,
    engine: str,
    *,
    duration: float | None = None,
    dt: float | None = None,
    video_fps: float | None = None,
    video_size: tuple[int, int] = (640, 360),
) -> MemoryEstimate:
    """The memory a run of ``scenario`` on ``engine`` needs at its peak (see the module docstring).

    ``video_fps``: the frame rate of a video to render after the run (None: no video).
    """
    discrete = scenario.kind == "discrete"
    duration = scenario.duration if duration is None else duration
    dt = 1 if discrete else (scenario.dt if dt is None else dt)
    steps = schedule_steps(duration, dt)
    samples = steps + 1
    n = scenario.n_agents
    m = 4 if isinstance(scenario, RobotScenario) else len(scenario.x0[0])
    graphs = len(scenario.schedule.graphs)
    other = {"laplacians": 2 * graphs * n * n * NUMBER}
    dwell_steps = max(1.0, scenario.schedule.min_dwell / dt)
    other["segments"] = (math.floor(samples / dwell_steps) + 1) * SEGMENT_BYTES

    if engine == "mujoco":
        # qpos qvel graph, the controller's records (torque, u, measured) | columns x u tau joints
        numbers = 2 * n + 2 * n + 1 + 3 * n + 4 * n + 4 * n + n + n + 4 * n
        if getattr(scenario, "observer", False):
            numbers += 4 * n + 4 * n  # act, and the estimates taken from it
        sensing = getattr(scenario, "sensing", None)
        if sensing is not None and not sensing.ideal:
            numbers += n  # the measured angles kept in the trajectory
        other["world"] = n * WORLD_BYTES_PER_ARM
        if isinstance(scenario, RobotScenario):
            network, actuation = run_delays(scenario, dt, steps)
            other["network delay"] = (network + 1) * (n + 1) * NUMBER
            other["actuation delay"] = (actuation + 1) * 2 * n * NUMBER
    elif discrete:
        numbers = n * m + n * m + n + 1  # states estimates inputs graph
    elif isinstance(scenario, RobotScenario) and scenario.observer:  # the ODE of arms and observers, sampled by DOP853
        # samples (8N), states (4N), inputs and torques (N each), and the temporaries of the torque
        # formula over whole trajectories, graph by graph (about 12N, measured with tracemalloc)
        numbers = 8 * n + 4 * n + n + n + 12 * n + 1
    else:
        observer = scenario.kind == "lti" or bool(getattr(scenario, "observer", False))
        dim = (2 if observer else 1) * n * m
        if scenario.kind == "robot":  # the peak is in the torque formula, once the inputs are known
            numbers = dim + n + 4 * n + n + 4 * n + 1  # samples, inputs, joints, torques, temporaries, graph
        else:  # the peak is while the inputs are computed graph by graph
            numbers = dim + dim + n + 1  # samples, their copy in apply_by_graph, inputs, graph
        other["closed-loop matrices"] = (graphs + EXPM_WORK_MATRICES) * dim * dim * NUMBER
    if video_fps is not None:
        other["video frames"] = video_frames_bytes(duration, samples, video_fps, video_size)
    return MemoryEstimate(samples, numbers * NUMBER, other)


def video_frames_bytes(duration: float, samples: int, fps: float, size: tuple[int, int]) -> int:
    """Bytes of a video's frames (``size = (width, height)``, RGB), all rendered before they are encoded."""
    frames = math.floor(duration * fps) + 2  # sample_rows: one a tick, plus the last sample
    width, height = size
    return min(frames, samples) * width * height * 3


def physical_memory() -> int | None:
    """This machine's physical memory in bytes (None where the OS does not say)."""
    return sysmem.physical_memory()


format_bytes = sysmem.format_bytes


_SHORTER = "use a shorter --duration or a larger --dt"
_PARTS = {  # name: (what it is, in a message; what makes it smaller)
    "segments": ("the schedule's step segments", _SHORTER),
    "video frames": ("video frames", "use a lower --video-fps or a shorter --duration"),
    "trajectory table": (
        "the trajectory's table (.npz holds whole columns)",
        "write the trajectory as .parquet or .csv",
    ),
    "closed-loop matrices": ("dense closed-loop matrices", "use fewer agents, or for robot arms --engine mujoco"),
    "laplacians": ("dense Laplacians", "use fewer agents"),
    "world": ("the MuJoCo world", "use fewer arms"),
    "network delay": ("messages in flight for network.delay_s", "use a shorter network.delay_s or --duration"),
    "actuation delay": ("torques in flight for controller.delay_s", "use a shorter controller.delay_s or --duration"),
}


def check_fits(estimate: MemoryEstimate, *, available: int | None = None, discrete: bool = False) -> None:
    """``ValueError`` if ``estimate.total`` exceeds ``available`` bytes (default: the physical
    memory, or less if this process is limited: a cgroup, ``ulimit -v``).

    The message says how much is needed, for what (the trajectory, and the largest other part
    if it is more than a tenth of the total) and what would shrink the larger of the two.
    """
    where = "this machine's"
    if available is None:
        available, limit = physical_memory(), sysmem.process_limit()
        if limit is not None and (available is None or limit < available):
            available, where = limit, "the memory this process may use,"
    if available is None or estimate.total <= available:
        return
    what = f"{estimate.samples:,} samples x {estimate.bytes_per_sample} bytes of trajectory arrays"
    advice = _SHORTER
    name, size = max(estimate.other.items(), key=lambda kv: kv[1], default=("", 0))
    if size > estimate.total / 10:
        what += f", and {format_bytes(size)} of {_PARTS[name][0]}"
        if size > estimate.trajectory_bytes:
            advice = _PARTS[name][1]
    if discrete:
        advice = advice.replace(" or a larger --dt", "")
    raise ValueError(
        f"this run needs about {format_bytes(estimate.total)} of memory ({what}), more than "
        f"{where} {format_bytes(available)}; {advice}"
    )
