"""What a physical arm and a real network add to a robot scenario (docs/robots.md).

Four optional sections of a robot scenario file, each a frozen dataclass whose defaults are
the ideal run of the paper: :class:`Sensing` (what each controller measures: the joints, or
the link angle alone for an observer; noise and encoder quantisation), :class:`ControllerTiming`
(sample-and-hold at ``rate_hz`` and an actuation delay), :class:`Network` (a delay and a loss
probability per directed edge and per sample) and :class:`Plant` (MuJoCo's own joint damping,
dry friction, rotor armature, a saturating motor, and seeded parameter mismatch).

Invalid values raise :class:`EffectError`, a ``ValueError`` that names the scenario-file field
(``network.loss``) so the loader can report it in its one-line form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from mjconsensus.theory.robot import RobotParams, below_point_mass
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, Schedule, is_multiple_of

__all__ = [
    "EffectError",
    "MEASURES",
    "Sensing",
    "ControllerTiming",
    "Network",
    "Plant",
    "MISMATCHED",
    "steps_per_sample",
    "delay_samples",
    "run_delays",
    "timing_problem",
    "plant_arms",
    "active_effects",
    "reference_refusal",
    "WithEffects",
]

MEASURES = ("joints", "link_angle")
MISMATCHED = ("mass", "com_length", "link_inertia", "rotor_inertia", "stiffness")  # drawn per arm by Plant.mismatch
_MAX_REDRAWS = 1000  # mismatch: draws per arm before giving up on I >= M L^2


class EffectError(ValueError):
    """A bad value in one of these sections: ``field`` is its dotted scenario-file path."""

    def __init__(self, field: str, reason: str):
        self.field, self.reason = field, reason
        super().__init__(f"{field}: {reason}")


def _number(
    section: str,
    name: str,
    v,
    *,
    lo_open: bool = False,
    hi: float | None = None,
    hi_open: bool = False,
    finite: bool = True,
    what: str = "a number",
) -> float:
    """``v`` as a float that is >= 0 (> 0 with ``lo_open``), at most ``hi``, finite unless ``finite=False``."""
    path = f"{section}.{name}"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise EffectError(path, f"expected {what}, found {type(v).__name__}")
    x = float(v)
    bad = math.isnan(x) or (finite and not math.isfinite(x))
    bad = bad or (x <= 0 if lo_open else x < 0)
    if hi is not None:
        bad = bad or (x >= hi if hi_open else x > hi)
    if bad:
        raise EffectError(path, f"expected {what}, found {v!r}")
    return x


def _seed(section: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
        raise EffectError(f"{section}.seed", f"expected a non-negative integer seed, found {v!r}")
    return int(v)


@dataclass(frozen=True)
class Sensing:
    """What each arm's controller measures, once per controller sample.

    Attributes:
      measure: ``"joints"`` (link and rotor angle and velocity) or ``"link_angle"`` (the link
        angle alone, read from the arm's ``jointpos`` sensor; needs an observer).
      noise_std: standard deviation of white Gaussian noise added to each measured channel
        per sample [rad, rad/s]; 0 = none.
      encoder_counts: counts per revolution: measured angles are rounded to multiples of
        ``2 pi / encoder_counts``; 0 = no quantisation.
      seed: seed of the noise draws.
    """

    measure: str = "joints"
    noise_std: float = 0.0
    encoder_counts: int = 0
    seed: int = 1

    def __post_init__(self) -> None:
        if self.measure not in MEASURES:
            raise EffectError(
                "sensing.measure", f"expected one of {', '.join(map(repr, MEASURES))}, found {self.measure!r}"
            )
        object.__setattr__(
            self,
            "noise_std",
            _number("sensing", "noise_std", self.noise_std, what="a standard deviation >= 0 [rad, rad/s]"),
        )
        c = self.encoder_counts
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0:
            raise EffectError(
                "sensing.encoder_counts",
                f"expected a whole number of counts per revolution >= 0 (0: none), found {c!r}",
            )
        object.__setattr__(self, "encoder_counts", int(c))
        object.__setattr__(self, "seed", _seed("sensing", self.seed))

    @property
    def observer(self) -> bool:
        return self.measure == "link_angle"

    @property
    def angle_step(self) -> float:
        """The encoder's resolution [rad], 0 without quantisation."""
        return 2 * math.pi / self.encoder_counts if self.encoder_counts else 0.0

    @property
    def ideal(self) -> bool:
        return self.measure == "joints" and self.noise_std == 0 and self.encoder_counts == 0


@dataclass(frozen=True)
class ControllerTiming:
    """When the controller acts.

    Attributes:
      rate_hz: 0 (default): the torque is evaluated at every integrator stage from the state of
        that stage; else sampled at ``rate_hz`` and held between samples (zero-order hold).
      delay_s: the torque computed from a sample is applied this much later [s]: a whole number
        of samples (of time steps when ``rate_hz = 0``, and the controller then samples every step).
      python: ``"/abs/path/file.py:Class"``, a user ``mc.Controller`` to run instead of the
        built-in protocol (the file's path is relative to the scenario file in the file); "": none.
      params: keyword arguments for its constructor.
    """

    rate_hz: float = 0.0
    delay_s: float = 0.0
    python: str = ""
    params: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "rate_hz",
            _number("controller", "rate_hz", self.rate_hz, what="a sample rate >= 0 [Hz] (0: every integrator stage)"),
        )
        object.__setattr__(self, "delay_s", _number("controller", "delay_s", self.delay_s, what="a delay >= 0 [s]"))
        if not isinstance(self.python, str):
            raise EffectError("controller.python", f"expected 'file.py:ClassName', found {type(self.python).__name__}")
        if not isinstance(self.params, Mapping) or not all(isinstance(k, str) for k in self.params):
            raise EffectError("controller.params", "expected a table of keyword arguments, e.g. {threshold = 0.01}")
        if self.params and not self.python:
            raise EffectError("controller.params", "applies with controller.python only")

    @property
    def continuous(self) -> bool:
        """The torque follows the state at every integrator stage (no sampling, no delay)."""
        return self.rate_hz == 0 and self.delay_s == 0


@dataclass(frozen=True)
class Network:
    """The messages ``K2 x_j`` that agents send their neighbours: one per sample on each directed edge
    of that sample's graph (a link that is switched off carries nothing).

    Attributes:
      delay_s: a message arrives this much after it was sent [s] (a whole number of samples).
      loss: probability that a message is lost, independently per edge and sample. On each edge
        of the active graph the receiver uses the last message that has arrived on it (none yet:
        the edge contributes nothing).
      seed: seed of the loss draws.
    """

    delay_s: float = 0.0
    loss: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_s", _number("network", "delay_s", self.delay_s, what="a delay >= 0 [s]"))
        object.__setattr__(self, "loss", _number("network", "loss", self.loss, hi=1.0, what="a probability in [0, 1]"))
        object.__setattr__(self, "seed", _seed("network", self.seed))

    @property
    def ideal(self) -> bool:
        """Every neighbour's current value, at every integrator stage (the paper's protocol)."""
        return self.delay_s == 0 and self.loss == 0


@dataclass(frozen=True)
class Plant:
    """The simulated arms where they differ from ``[agent]`` (which stays the controller's model).

    Attributes:
      damping: viscous joint damping on link and rotor [N m s/rad].
      frictionloss: dry (Coulomb) friction on link and rotor [N m].
      armature: rotor armature, added to the rotor's inertia [kg m^2].
      torque_saturation: the motor's range [N m]: MuJoCo clamps the torque to
        ``[-torque_saturation, torque_saturation]``; ``inf`` = none.
      mismatch: each simulated arm's M, L, I, J, k are drawn uniformly within this relative
        distance of the nominal ones (redrawn where they would give I < M L^2); 0 = none.
      seed: seed of the mismatch draws.
    """

    damping: float = 0.0
    frictionloss: float = 0.0
    armature: float = 0.0
    torque_saturation: float = math.inf
    mismatch: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        for name, what in (
            ("damping", "a damping >= 0 [N m s/rad]"),
            ("frictionloss", "a dry friction torque >= 0 [N m]"),
            ("armature", "a rotor armature >= 0 [kg m^2]"),
        ):
            object.__setattr__(self, name, _number("plant", name, getattr(self, name), what=what))
        object.__setattr__(
            self,
            "torque_saturation",
            _number(
                "plant",
                "torque_saturation",
                self.torque_saturation,
                lo_open=True,
                finite=False,
                what="a positive torque [N m], or inf for none",
            ),
        )
        object.__setattr__(
            self,
            "mismatch",
            _number("plant", "mismatch", self.mismatch, hi=1.0, hi_open=True, what="a relative spread in [0, 1)"),
        )
        object.__setattr__(self, "seed", _seed("plant", self.seed))

    @property
    def saturates(self) -> bool:
        return math.isfinite(self.torque_saturation)

    @property
    def ideal(self) -> bool:
        return self == Plant(seed=self.seed)


def steps_per_sample(timing: ControllerTiming, dt: float) -> int:
    """Time steps per controller sample: ``1 / (rate_hz dt)``, or 1 when ``rate_hz = 0``."""
    return 1 if timing.rate_hz == 0 else int(round(1.0 / (timing.rate_hz * dt)))


def delay_samples(delay_s: float, timing: ControllerTiming, dt: float) -> int:
    """A delay in controller samples (time steps when ``rate_hz = 0``)."""
    return int(round(delay_s / (steps_per_sample(timing, dt) * dt)))


def run_delays(sc: WithEffects, dt: float, steps: int | None = None) -> tuple[int, int]:
    """``(network, actuation)`` delays in controller samples, for a run of ``steps`` time steps.

    Capped at one more than the run's last sample (``steps // period``, the row recorded after
    the last step included): a message or a torque delayed that long never arrives within the
    run, so any longer delay acts the same. The controllers keep one slot per sample of delay,
    so the cap bounds those buffers by the run's length. ``steps=None``: not capped.
    """
    timing = sc.controller
    delays = delay_samples(sc.network.delay_s, timing, dt), delay_samples(timing.delay_s, timing, dt)
    if steps is None:
        return delays
    cap = steps // steps_per_sample(timing, dt) + 1
    return min(delays[0], cap), min(delays[1], cap)


def _dwell_grid(schedule: Schedule) -> tuple[str, list[float]]:
    """The scenario-file field and the times every switch falls on a multiple of."""
    if isinstance(schedule, PeriodicSchedule):
        return "schedule.dwell", [schedule.dwell]
    if isinstance(schedule, ExplicitSchedule):
        return "schedule.switches", list(schedule.switch_times[1:])
    if isinstance(schedule, RandomSchedule):
        return "schedule.quantum", [schedule.quantum]
    return "schedule", []


MAX_STEPS_PER_SAMPLE = 2**31 - 1


def _whole_multiple(x: float, unit: float) -> bool:
    """``x`` is 0 or ``k unit`` for a whole ``k >= 1`` (a positive ``x`` shorter than ``unit`` is not)."""
    return x == 0 or (x >= unit * (1 - 1e-9) and is_multiple_of(x, unit))


def timing_problem(timing: ControllerTiming, network: Network, dt: float, schedule: Schedule) -> EffectError | None:
    """Why the sample period or a delay does not fit the step grid or the switching, or None.

    ``1 / rate_hz`` must be a whole number of steps and divide every dwell time (so each sample
    sees one graph); both delays must be whole numbers of samples (of steps when ``rate_hz = 0``).
    """
    unit, unit_text = dt, f"time steps of dt = {dt:g} s"
    if timing.rate_hz > 0:
        period = 1.0 / timing.rate_hz
        if period < dt * (1 - 1e-9) or not is_multiple_of(period, dt):
            return EffectError(
                "controller.rate_hz",
                f"expected a sample period 1 / rate_hz that is a whole number of time steps of dt = {dt:g} s, "
                f"found {timing.rate_hz:g} Hz (period {period:g} s)",
            )
        if period / dt > MAX_STEPS_PER_SAMPLE:
            # the compiled controller counts steps per sample in a C int
            return EffectError(
                "controller.rate_hz",
                f"expected a sample period of at most {MAX_STEPS_PER_SAMPLE} time steps of dt = {dt:g} s, "
                f"found {timing.rate_hz:g} Hz (period {period:g} s, {period / dt:.3g} steps)",
            )
        unit, unit_text = steps_per_sample(timing, dt) * dt, f"controller samples of {period:g} s"
        field, times = _dwell_grid(schedule)
        if isinstance(schedule, RandomSchedule) and schedule.quantum == 0:
            return EffectError(
                "controller.rate_hz",
                "expected dwell times on a grid the sample period divides, found a random schedule with no quantum",
            )
        for t in times:
            if not _whole_multiple(t, unit):
                return EffectError(
                    "controller.rate_hz",
                    f"expected a sample period 1 / rate_hz that divides every dwell time, found period {period:g} s "
                    f"and {field} with {t:g} s",
                )
    for field, value in (("controller.delay_s", timing.delay_s), ("network.delay_s", network.delay_s)):
        if not _whole_multiple(value, unit):
            return EffectError(field, f"expected a whole number of {unit_text}, found {value:g} s")
    return None


def plant_arms(nominal: tuple[RobotParams, ...], plant: Plant) -> tuple[RobotParams, ...]:
    """The simulated arms: the nominal ones, or with ``plant.mismatch``, seeded draws around them.

    Each arm's M, L, I, J, k is ``nominal * (1 + e)``, ``e`` uniform in ``[-mismatch, mismatch]``,
    arm by arm in order; a draw that gives ``I < M L^2`` (no rigid link has it) is redrawn.
    """
    if plant.mismatch == 0:
        return tuple(nominal)
    rng = np.random.default_rng(plant.seed)
    out = []
    for i, p in enumerate(nominal):
        for _ in range(_MAX_REDRAWS):
            e = rng.uniform(-plant.mismatch, plant.mismatch, size=len(MISMATCHED))
            v = {name: float(getattr(p, name) * (1 + ei)) for name, ei in zip(MISMATCHED, e)}
            if not below_point_mass(v["link_inertia"], v["mass"] * v["com_length"] ** 2):
                break
        else:
            raise EffectError(
                "plant.mismatch",
                f"expected a mismatch that leaves arm {i + 1} a possible link (I >= M L^2) in some of "
                f"{_MAX_REDRAWS} draws, found none at {plant.mismatch:g}",
            )
        out.append(RobotParams(**{f.name: v.get(f.name, getattr(p, f.name)) for f in fields(RobotParams)}))
    return tuple(out)


def _text(v) -> str:
    return repr(v) if isinstance(v, str) else f"{v:g}"


class WithEffects(Protocol):
    """What :func:`active_effects` reads: a :class:`~mjconsensus.scenarios.types.RobotScenario`'s four sections."""

    @property
    def sensing(self) -> Sensing: ...
    @property
    def controller(self) -> ControllerTiming: ...
    @property
    def network(self) -> Network: ...
    @property
    def plant(self) -> Plant: ...


def active_effects(sc: WithEffects) -> list[tuple[str, str]]:
    """``(field, "field = value")`` for every setting of a robot scenario that departs from the ideal arms.

    The observer (``sensing.measure = "link_angle"``) is not listed: it has its own theory.
    """
    out = []
    for section, neutral in (
        ("sensing", Sensing(seed=sc.sensing.seed, measure=sc.sensing.measure)),
        ("controller", ControllerTiming()),
        ("network", Network(seed=sc.network.seed)),
        ("plant", Plant(seed=sc.plant.seed)),
    ):
        value = getattr(sc, section)
        for f in fields(value):
            v = getattr(value, f.name)
            if f.name in ("seed", "params") or v == getattr(neutral, f.name):
                continue
            if f.name == "python":  # a user controller, named by its file and class
                v = v.rsplit("/", 1)[-1]
            out.append((f"{section}.{f.name}", f"{section}.{f.name} = {_text(v)}"))
    return out


def reference_refusal(sc: WithEffects) -> EffectError | None:
    """Why the reference engine cannot run this robot scenario (it models the ideal arms, observers at most)."""
    effects = active_effects(sc)
    if not effects:
        return None
    field, setting = effects[0]
    return EffectError(
        field,
        f"the reference engine simulates the ideal arms only (with observers at most); {setting} "
        f"needs the mujoco engine",
    )
