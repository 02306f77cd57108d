"""One stepping interface for a MuJoCo run, with a native and a Python implementation.

A :class:`Stepper` takes the steps of a run in chunks: :meth:`Stepper.advance` ``(k, n, graph)``
takes steps ``k .. k + n - 1`` under one graph, records ``qpos``/``qvel``/``act`` after each
into the run's :class:`Rows` and returns an :class:`Outcome` (steps done; why it stopped, if it
did). Three implementations, chosen by :func:`make_stepper`:

- :class:`NativeStepper`: the compiled controller; C steps the chunk, checks after every step.
- :class:`PythonStepper`: a Python control callback at every integrator stage (the readable
  built-in controller, or a user ``mc.Controller`` with ``rate_hz = 0``); one ``mj_step`` per call.
- :class:`SampledStepper`: a user ``mc.Controller`` with ``rate_hz > 0``: Python once per
  sample (measure, transmit, act: :mod:`mjconsensus.simulation.stages`), then C steps to the
  next sample with the action held (the compiled controller in its ``F_EXTERNAL`` mode applies
  the linearising torque, actuation delay, saturation and the observers, as for the built-in one).

:class:`SampledStepper` also offers the stages one by one (:meth:`~SampledStepper.observe`,
:meth:`~SampledStepper.transmit`, :meth:`~SampledStepper.set_action`, :meth:`~SampledStepper.steps`)
for a caller that supplies each sample's action from outside
(:class:`~mjconsensus.simulation.session.SampleSession`).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan, Tally
from mjconsensus.simulation.controller import ConsensusController, ControllerRecords, run_info
from mjconsensus.simulation.interface import (
    Controller,
    Inbox,
    Observation,
    check_controller,
    checked_action,
    checked_messages,
    controller_name,
    start_controller,
)
from mjconsensus.simulation.native import STOP_REASONS, NativeController, NativeUnavailable, active
from mjconsensus.simulation.native_fields import WORK_COLUMNS
from mjconsensus.simulation.request import CONTROLLERS
from mjconsensus.simulation.stages import Network
from mjconsensus.theory.robot import torque_limit_reason

__all__ = [
    "Rows",
    "Outcome",
    "Stepper",
    "NativeStepper",
    "PythonStepper",
    "SampledStepper",
    "make_stepper",
    "control_callback",
    "keep_callback",
    "release_callback",
    "divergence_reason",
]

_Y, _Q_ROTOR, _DQ_ROTOR = (WORK_COLUMNS.index(c) for c in ("y", "q_rotor", "dq_rotor"))

# Warnings that mean the numbers no longer mean anything (checked after every step).
FATAL_WARNINGS = [
    (int(getattr(mujoco.mjtWarning, f"mjWARN_{n}")), n) for n in ("BADQPOS", "BADQVEL", "BADQACC", "BADCTRL", "INERTIA")
]


_kept: list[object] = []  # the native callback keep_callback left installed (at most one)


def keep_callback(fn: object) -> None:
    """Install ``fn``, the compiled controller's callback, and leave it installed after (for a run
    stepped one sample at a time: installing it at every sample costs more than the sample).

    Only the compiled callback may be kept: it does nothing while no controller is active
    (:func:`~mjconsensus.simulation.native.active`), so MuJoCo steps of anything else are left
    alone. :func:`control_callback` and :func:`release_callback` remove it (and so at exit).
    """
    cur = mujoco.get_mjcb_control()
    if cur is fn and _kept:
        return
    release_callback()
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("a MuJoCo control callback is already installed in this process")
    mujoco.set_mjcb_control(fn)
    _kept.append(fn)


def release_callback() -> None:
    """Remove the callback :func:`keep_callback` left installed (if it still is)."""
    if _kept:
        fn = _kept.pop()
        if mujoco.get_mjcb_control() is fn:
            mujoco.set_mjcb_control(None)


atexit.register(release_callback)


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None] | object) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's process-global control callback; always remove it after."""
    release_callback()
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("a MuJoCo control callback is already installed in this process")
    mujoco.set_mjcb_control(fn)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


@dataclass
class Rows:
    """The run's state after every step: row ``k`` is after step ``k`` (row 0: the start)."""

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray

    @classmethod
    def empty(cls, m: mujoco.MjModel, n_steps: int) -> Rows:
        return cls(np.empty((n_steps + 1, m.nq)), np.empty((n_steps + 1, m.nv)), np.empty((n_steps + 1, m.na)))

    def keep(self, k: int, d: mujoco.MjData) -> None:
        """Row ``k`` is the state in ``d`` now."""
        self.qpos[k], self.qvel[k], self.act[k] = d.qpos, d.qvel, d.act


@dataclass(frozen=True)
class Outcome:
    """What :meth:`Stepper.advance` did: ``done`` = the step count reached (steps ``< done`` are
    recorded); ``reason``: why the run diverged (None: it did not); ``interrupted``: Ctrl-C."""

    done: int
    reason: str | None = None
    interrupted: bool = False


def divergence_reason(ctrl: Any, d: mujoco.MjData, torque_limit: float | None) -> str | None:
    """Why the state after a step ends the run (None: it does not); the same checks, in the same
    order, as ``check`` in native_controller.c. ``ctrl``: what ran it (``error``, ``max_abs_torque``)."""
    if ctrl.error is not None:
        e = ctrl.error
        return str(e) if type(e).__name__ == "ControllerError" else f"the controller raised {type(e).__name__}: {e}"
    bad = [name for i, name in FATAL_WARNINGS if d.warning[i].number]
    if bad:
        return "MuJoCo warned " + ", ".join(bad)
    if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))):
        return "the state became non-finite"
    if not np.isfinite(ctrl.max_abs_torque):
        return "the torque became non-finite"
    if torque_limit is not None and ctrl.max_abs_torque > torque_limit:
        return torque_limit_reason(ctrl.max_abs_torque, torque_limit)
    return None


class Stepper:
    """The stepping interface (see the module docstring); ``name`` says which controller runs."""

    name: str
    ctrl: ConsensusController | NativeController

    def __init__(self, world: ArmsWorld, plan: ControlPlan, rows: Rows, torque_limit: float | None):
        self.world, self.plan, self.rows, self.torque_limit = world, plan, rows, torque_limit

    def installed(self) -> contextlib.AbstractContextManager:
        """While in effect, MuJoCo's control callback is this stepper's."""
        raise NotImplementedError

    def advance(self, k: int, n: int, graph: int) -> Outcome:
        """Take steps ``k .. k + n - 1`` under ``graph`` (an index into the plan's graphs), recording
        each into the rows; stop at the first step that fails its checks (not recorded)."""
        raise NotImplementedError

    def tally(self) -> Tally:
        """The peaks and message counts so far."""
        return self.ctrl.tally()

    def restore(self, t: Tally) -> None:
        """Set the peaks and message counts back to ``t`` (a pass the run does not keep)."""
        self.ctrl.restore(t)

    def initial_estimates(self) -> np.ndarray:
        """``s_i(0)``: the plan's, else each arm's first measured link angle (sample 0) and zeros."""
        plan, w = self.plan, self.world
        if plan.s0 is not None:
            return plan.s0
        s0 = np.zeros((plan.n, 4))
        self.ctrl.prepare(0, 1)
        s0[:, 0] = self.ctrl.measure_link_angles(w.data.sensordata[w.link_sensor], 0)
        return s0

    def evaluate_last(self, k: int, graph: int) -> None:
        """One forward pass at row ``k``, so the controller records that row (what it would apply
        next). No step applies it, so it counts for nothing: peaks and messages are set back."""
        m, d = self.world.model, self.world.data
        r = self.rows
        d.qpos[:], d.qvel[:], d.act[:] = r.qpos[k], r.qvel[k], r.act[k]
        d.time = k * self.plan.dt
        self.ctrl.graph = graph
        self.ctrl.prepare(k, k + 1)
        before = self.tally()
        self._before_last(k, graph)
        self.ctrl.begin_step(k)
        with np.errstate(all="ignore"):
            mujoco.mj_forward(m, d)
        self.restore(before)

    def _before_last(self, k: int, graph: int) -> None:
        pass


class NativeStepper(Stepper):
    """The compiled controller: C computes the torque at every stage and steps the chunk."""

    name = "native"

    def __init__(self, world, plan, rows, torque_limit, records, *, external: str | None = None):
        super().__init__(world, plan, rows, torque_limit)
        self.ctrl = self.fast = NativeController(world, plan, records, external=external)

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        with control_callback(self.fast.callback), active(self.fast):
            yield

    def advance(self, k: int, n: int, graph: int) -> Outcome:
        self.fast.graph = graph
        self.fast.prepare(k, k + n)
        return self._steps(k, n)

    def _steps(self, k: int, n: int) -> Outcome:
        m, d, r = self.world.model, self.world.data, self.rows
        out = slice(k + 1, k + 1 + n)
        got, code = self.fast.run(m, d, k, n, r.qpos[out], r.qvel[out], r.act[out], self.torque_limit)
        if code:
            return Outcome(k + got, divergence_reason(self.fast, d, self.torque_limit) or STOP_REASONS[code])
        return Outcome(k + got)


class PythonStepper(Stepper):
    """A Python control callback at every integrator stage; one ``mj_step`` per Python call."""

    def __init__(self, world, plan, rows, torque_limit, records, protocol: Controller | None = None):
        super().__init__(world, plan, rows, torque_limit)
        self.ctrl = ConsensusController(world, plan, records, protocol)
        self.name = "python" if protocol is None else controller_name(protocol)

    def installed(self) -> contextlib.AbstractContextManager:
        return control_callback(self.ctrl)

    def advance(self, k: int, n: int, graph: int) -> Outcome:
        ctrl, m, d = self.ctrl, self.world.model, self.world.data
        ctrl.graph = graph
        ctrl.prepare(k, k + n)
        for kk in range(k, k + n):
            before = ctrl.tally()
            ctrl.begin_step(kk)
            mujoco.mj_step(m, d)
            if ctrl.interrupted:
                ctrl.restore(before)
                return Outcome(kk, interrupted=True)
            why = divergence_reason(ctrl, d, self.torque_limit)
            if why is not None:  # the step is not kept; the torque it asked for is reported
                ctrl.restore(replace(before, peak_requested=ctrl.max_abs_torque))
                return Outcome(kk, why)
            self.rows.keep(kk + 1, d)
        return Outcome(k + n)


class SampledStepper(NativeStepper):
    """A Python controller once per sample; between samples C steps with the action held.

    ``controller``: the ``mc.Controller`` called at each sample; None: the caller supplies each
    sample's action with :meth:`observe`, :meth:`transmit`, :meth:`set_action` and :meth:`steps`
    (``level`` says what the action is; :class:`~mjconsensus.simulation.session.SampleSession`).
    """

    def __init__(self, world, plan, rows, torque_limit, records, controller: Controller | None, level: str):
        if plan.continuous:
            raise ValueError("a per-sample controller needs [controller] rate_hz > 0 (or a delay_s)")
        if plan.observer and not world.has_observers:
            raise ValueError("the plan runs observers, the world has no observer actuators")
        super().__init__(world, plan, rows, torque_limit, records, external=level)
        self.controller = controller
        self._who_act, self._who_message = (f"controller {type(controller).__name__}.{f}" for f in ("act", "message"))
        self.name = "python:external" if controller is None else controller_name(controller)
        self.network = Network(plan)
        self.adjacency = plan.adjacency
        self.error: BaseException | None = None
        self._graph = 0
        r = rows
        self._addr = (r.qpos.ctypes.data, r.qvel.ctypes.data, r.act.ctypes.data if world.model.na else None)
        self._row_bytes = (r.qpos.strides[0], r.qvel.strides[0], r.act.strides[0])
        self._limit = -1.0 if torque_limit is None else float(torque_limit)
        # What the per-sample path reads, looked up once (the model and data live as long as the world).
        # The two C calls of a sample through prototypes without argtypes, every argument a ctypes
        # object made here (the rows' addresses and the sample set in place): half the call's cost.
        self._m, self._d = (ctypes.c_void_p(a) for a in (world.model._address, world.data._address))
        self._period, self._dt, self._n = plan.period, plan.dt, plan.n
        self._observer, self._ideal = plan.observer, plan.ideal_network
        lib = self.fast._lib
        self._measure = ctypes.CFUNCTYPE(None)(_address(lib.mjc_measure))
        self._run = ctypes.CFUNCTYPE(ctypes.c_int)(_address(lib.mjc_run))
        self._sample = ctypes.c_longlong(0)
        self._rows = (ctypes.c_void_p(), ctypes.c_void_p(), None if world.model.na == 0 else ctypes.c_void_p())
        self._c_limit = ctypes.c_double(self._limit)
        if controller is not None:
            start_controller(controller, run_info(plan))

    def _lost(self, s: int) -> np.ndarray | None:
        lost = self.fast._draws[1]
        return None if lost is None else lost[s - self.fast._ctx.lost_base]

    def observe(self, k: int, graph: int) -> Observation:
        """What the controllers know at step ``k`` (a sample's step), before it is taken: measured
        by the C code (the same arithmetic the callback then applies at the step's first stage)."""
        self._graph = graph
        s = k // self._period
        fast = self.fast
        self._sample.value = s
        self._measure(self._m, self._d, fast._ctx_p, self._sample)
        w = fast.observed.copy()  # (WORK_COLUMNS, N), one row per quantity: fresh arrays, the caller may keep them
        if self._observer:
            return Observation(k * self._dt, w[:4].T, w[_Y], None, None, None, self.adjacency[graph], s)
        return Observation(k * self._dt, w[:4].T, w[0], w[1], w[_Q_ROTOR], w[_DQ_ROTOR], self.adjacency[graph], s)

    def transmit(self, obs: Observation, messages: np.ndarray) -> Inbox:
        """This sample's ``(N, M)`` messages over ``[network]``; the inbox the arms then hold."""
        if self._ideal:
            self.network.transmit_ideal(messages)
        else:
            self.network.transmit_delay(obs.sample, self._graph, messages, self._lost(obs.sample))
        return self.network.inbox()

    def set_action(self, action: np.ndarray) -> None:
        """This sample's ``(N,)`` action (u, or the torque at torque level), applied by the C code."""
        np.copyto(self.fast.action, action)

    def _decide(self, k: int, graph: int) -> None:
        ctrl, n = self.controller, self._n
        assert ctrl is not None
        obs = self.observe(k, graph)
        inbox = self.transmit(obs, checked_messages(self._who_message, ctrl.message(obs), n, obs.t))
        self.fast.action[:] = checked_action(self._who_act, ctrl.act(obs, inbox), n, obs.t)

    def _rows_at(self, row: int) -> tuple[ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p | None]:
        """The C pointers to row ``row`` of qpos, qvel, act (None: no act)."""
        (qpos, qvel, act), (bq, bv, ba), (pq, pv, pa) = self._addr, self._row_bytes, self._rows
        pq.value, pv.value = qpos + row * bq, qvel + row * bv
        if pa is not None:
            pa.value = act + row * ba
        return pq, pv, pa

    def steps(self, k: int, n: int) -> Outcome:
        """Take steps ``k .. k + n - 1`` (within one sample) with the action set."""
        fast = self.fast
        ctx = fast._ctx
        ctx.step, calls = k, ctx.ncall
        code = self._run(self._m, self._d, fast._ctx_p, int(n), *self._rows_at(k + 1), self._c_limit, fast._done_p)
        got = fast._done.value
        if fast.records is not None:
            fast.records.recorded = ctx.recorded
        if n and ctx.ncall == calls:  # e.g. a second copy of libmujoco: its steps are not controlled
            raise RuntimeError("MuJoCo stepped without calling the native controller: is its callback installed?")
        if code:
            return Outcome(k + got, divergence_reason(self, self.world.data, self.torque_limit) or STOP_REASONS[code])
        return Outcome(k + got)

    @property
    def max_abs_torque(self) -> float:
        return self.fast.max_abs_torque

    def tally(self) -> Tally:
        t = self.fast.tally()
        return replace(t, messages_sent=self.network.messages_sent, messages_lost=self.network.messages_lost)

    def restore(self, t: Tally) -> None:
        self.fast.restore(t)
        self.network.messages_sent, self.network.messages_lost = t.messages_sent, t.messages_lost

    def advance(self, k: int, n: int, graph: int) -> Outcome:
        period, end, net, fast = self.plan.period, k + n, self.network, self.fast
        fast.graph = graph
        fast.prepare(k, end)
        fast._ctx.step = k
        calls = fast._ctx.ncall
        run, m, d, ctx_p, done_p, done = self._run, self._m, self._d, fast._ctx_p, fast._done_p, fast._done
        decide, rows_at, limit = self._decide, self._rows_at, self._c_limit
        out: Outcome | None = None
        before, stepped = (net.messages_sent, net.messages_lost), False
        while k < end:
            sample = k % period == 0
            if sample:
                before = net.messages_sent, net.messages_lost  # a sample that is not kept is taken back
                try:
                    decide(k, graph)
                except KeyboardInterrupt:
                    net.messages_sent, net.messages_lost = before
                    out = Outcome(k, interrupted=True)
                    break
                except Exception as e:
                    net.messages_sent, net.messages_lost = before
                    self.error = e
                    out = Outcome(k, divergence_reason(self, self.world.data, self.torque_limit))
                    break
            stop = min(end, (k // period + 1) * period)
            code = run(m, d, ctx_p, stop - k, *rows_at(k + 1), limit, done_p)
            stepped = True
            got = done.value
            k += got
            if code:
                if sample and got == 0:  # the sample's first step failed: its messages are not kept
                    net.messages_sent, net.messages_lost = before
                reason = divergence_reason(self, self.world.data, self.torque_limit) or STOP_REASONS[code]
                out = Outcome(k, reason)
                break
        if fast.records is not None:
            fast.records.recorded = int(fast._ctx.recorded)
        if stepped and fast._ctx.ncall == calls:  # e.g. a second copy of libmujoco: its steps are not controlled
            raise RuntimeError(
                "MuJoCo stepped without calling the native controller: is it installed with control_callback?"
            )
        return out or Outcome(k)

    def _before_last(self, k: int, graph: int) -> None:
        if self.controller is not None and k % self.plan.period == 0:
            with contextlib.suppress(Exception):
                self._decide(k, graph)


def _address(fn: Any) -> int:
    """The C address of a ctypes function."""
    address = ctypes.cast(fn, ctypes.c_void_p).value
    assert address is not None
    return address


def make_stepper(
    kind: str | Controller,
    world: ArmsWorld,
    plan: ControlPlan,
    rows: Rows,
    torque_limit: float | None,
    records: ControllerRecords,
) -> Stepper:
    """The stepper for ``kind``: one of :data:`CONTROLLERS`, or an ``mc.Controller``.

    ``"auto"`` is the compiled controller if it can be built here, else the Python one with a
    ``RuntimeWarning`` saying why; ``"native"`` raises
    :class:`~mjconsensus.simulation.native.NativeUnavailable` instead. A user controller runs
    per sample with C stepping in between (``rate_hz > 0`` and the compiled code available),
    else in a Python callback at every stage.
    """
    import warnings

    if not isinstance(kind, str):
        ctrl = check_controller(kind)
        if not plan.continuous:
            try:
                return SampledStepper(world, plan, rows, torque_limit, records, ctrl, ctrl.level)
            except NativeUnavailable as e:
                warnings.warn(
                    f"native stepping unavailable, calling {type(ctrl).__name__} at every integrator stage: {e}",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return PythonStepper(world, plan, rows, torque_limit, records, ctrl)
    assert kind in CONTROLLERS, kind  # a name checked by request.check_mujoco_options
    if kind in ("auto", "native"):
        try:
            return NativeStepper(world, plan, rows, torque_limit, records)
        except NativeUnavailable as e:
            if kind == "native":
                raise
            warnings.warn(
                f"native controller unavailable, using the (much slower) Python one: {e}", RuntimeWarning, stacklevel=3
            )
    return PythonStepper(world, plan, rows, torque_limit, records)
