"""The public controller interface: ``mc.Controller``, what it observes and what it receives.

A controller is called once per controller sample (``[controller] rate_hz``; at every
integrator stage when ``rate_hz = 0``), vectorised over the N arms::

    class MyProtocol(mc.Controller):
        level = "protocol"            # act() returns u (N,); "torque": the motor torques (N,)
        def message(self, obs):       # what each arm broadcasts at this sample, (N, M)
            return obs.x
        def act(self, obs, inbox):    # inbox.value (N, N, M), inbox.valid (N, N)
            ...

At protocol level the project applies the feedback-linearising torque for ``u`` (with the
arms' nominal ``[agent]`` model, from the measured joints or the observer's estimate); at
torque level the action is the torque itself. Either way ``[controller] delay_s``
(actuation delay), the zero-order hold between samples and ``[plant]`` saturation follow,
exactly as for the compiled controller. This module is numpy only: defining a controller
does not import MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjconsensus.theory.robot import ArmParams

__all__ = ["Controller", "Observation", "Inbox", "RunInfo", "ControllerError", "LEVELS", "check_controller"]

LEVELS = ("protocol", "torque")
_add = np.add.reduce  # without ndarray.sum's Python wrapper: this runs at every controller sample
_F64 = np.dtype(np.float64)  # a singleton: ``is`` is the cheap test (another byte order takes the slow path)


class ControllerError(ValueError):
    """A user controller that cannot run, or returned an action that cannot be applied (one line)."""


@dataclass(eq=False, slots=True)
class Observation:
    """What the arms' controllers know at one sample (arms 0..N-1).

    Attributes:
      t: the sample's time [s].
      x: ``(N, 4)`` the linearised state ``(q, dq, x3, x4)`` as the controller knows it: computed
        from the measured joints with the nominal model, or the observer's estimate ``s_i``.
      q_link, dq_link, q_rotor, dq_rotor: ``(N,)`` as measured (after ``[sensing]`` noise and
        quantisation) [rad, rad/s]; with ``measure = "link_angle"`` only ``q_link`` (the others None).
      graph: ``(N, N)`` the active graph's weights: ``graph[i, j] = alpha_ij > 0`` when arm i
        receives from arm j (1 for an unweighted graph), else 0.
      sample: the sample's number (0, 1, ...).
    """

    t: float
    x: np.ndarray
    q_link: np.ndarray
    dq_link: np.ndarray | None
    q_rotor: np.ndarray | None
    dq_rotor: np.ndarray | None
    graph: np.ndarray
    sample: int = 0


@dataclass(eq=False, slots=True)
class Inbox:
    """The messages the arms hold at one sample, over the ``[network]`` model.

    Attributes:
      value: ``(N, N, M)`` the last message arm i received from arm j (finite, meaningless where not ``valid``).
      valid: ``(N, N)`` True where a message has arrived on edge ``(i, j)``. A message stays
        until a newer one arrives, also after the edge is switched off: weigh by ``obs.graph``.
    """

    value: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True, eq=False)
class RunInfo:
    """What a controller may read once, before the first sample (:meth:`Controller.start`).

    Attributes:
      n: arms. dt: the time step [s]. sample_period: seconds between samples (0: every stage).
      K1, K2: ``(4,)`` the scenario's protocol gains. K3: ``(4,)`` its observer gain, or None.
      arms: the nominal model of each arm (``link_inertia``, ``rotor_inertia``, ``stiffness``,
        ``mgl``: ``(N,)`` arrays; :class:`~mjconsensus.theory.robot.ArmParams`).
      laplacians: the graphs' ``(N, N)`` Laplacians, in the schedule's order.
      observer: the controller sees the observer's estimate (``[observer]``), not the joints.
    """

    n: int
    dt: float
    sample_period: float
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray | None
    arms: ArmParams
    laplacians: tuple[np.ndarray, ...]
    observer: bool


class Controller:
    """A user's controller for the arms: subclass it and define :meth:`act` (and :meth:`message`).

    ``level``: ``"protocol"`` (``act`` returns ``u``, ``(N,)``, for the linearised chain) or
    ``"torque"`` (``act`` returns the torques [N m], ``(N,)``). :meth:`start` is called once
    before the first sample with the run's :class:`RunInfo`.
    """

    level: str = "protocol"

    def start(self, run: RunInfo) -> None:
        """Called once before the first sample (default: nothing)."""

    def message(self, obs: Observation) -> np.ndarray:
        """What each arm broadcasts at this sample, ``(N, M)`` (default: ``obs.x``). A row of NaN
        means that arm sends nothing this sample (its receivers keep its last message)."""
        return obs.x

    def act(self, obs: Observation, inbox: Inbox) -> np.ndarray:
        """The action of every arm at this sample, ``(N,)``."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def check_controller(ctrl: object) -> Controller:
    """``ctrl`` if it can be run as a controller, else :class:`ControllerError` saying why."""
    name = type(ctrl).__name__
    act = getattr(type(ctrl), "act", None)
    if act is None or not callable(act) or act is Controller.act:
        raise ControllerError(f"controller {name} has no act(obs, inbox) method")
    level = getattr(ctrl, "level", "protocol")
    if level not in LEVELS:
        raise ControllerError(f"controller {name}: level must be one of {', '.join(map(repr, LEVELS))}, got {level!r}")
    if not callable(getattr(ctrl, "message", None)):
        raise ControllerError(f"controller {name} has no message(obs) method")
    return ctrl  # type: ignore[return-value]


def start_controller(ctrl: Controller, run: RunInfo) -> None:
    """``ctrl.start(run)``, its failure a one-line :class:`ControllerError`."""
    try:
        ctrl.start(run)
    except Exception as e:
        text = " ".join(str(e).split())
        raise ControllerError(
            f"controller {type(ctrl).__name__}.start raised {type(e).__name__}{': ' + text if text else ''}"
        ) from None


def controller_name(ctrl: object) -> str:
    """How a run names a user controller (``python:ClassName``)."""
    return f"python:{type(ctrl).__name__}"


def checked_action(who: str, action: object, n: int, t: float, *, finite: bool = True) -> np.ndarray:
    """``action`` as a ``(n,)`` float array, else :class:`ControllerError` (shape, type, non-finite
    unless ``finite=False``: the built-in protocol's blow-up is MuJoCo's to report). ``who``
    returned it (``"controller MyProtocol.act"``)."""
    if type(action) is np.ndarray and action.dtype is _F64 and action.shape == (n,):
        if not finite or math.isfinite(_add(action)):  # a finite sum: every entry is finite
            return action
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(
            f"{who} returned {type(action).__name__} at t = {t:.6g} s; expected an array of shape ({n},)"
        ) from None
    if a.shape != (n,):
        raise ControllerError(f"{who} returned shape {a.shape} at t = {t:.6g} s; expected ({n},)")
    if finite and not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ControllerError(f"{who} returned a non-finite action at t = {t:.6g} s (arm {bad + 1}: {a[bad]})")
    return a


def checked_messages(who: str, messages: object, n: int, t: float) -> np.ndarray:
    """``messages`` as an ``(n, M)`` float array (a ``(n,)`` one is ``(n, 1)``), else :class:`ControllerError`."""
    if type(messages) is np.ndarray and messages.dtype is _F64 and messages.ndim == 2 and messages.shape[0] == n:
        return messages
    try:
        m = np.asarray(messages, dtype=float)
    except (TypeError, ValueError):
        m = np.empty(0)
    if m.ndim == 1 and m.shape == (n,):
        m = m[:, None]
    if m.ndim != 2 or m.shape[0] != n:
        found = f"shape {m.shape}" if m.size or m.ndim > 1 else type(messages).__name__
        raise ControllerError(f"{who} returned {found} at t = {t:.6g} s; expected shape ({n}, M)")
    return m
