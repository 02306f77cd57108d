"""Exact reference simulations of the paper's closed loops (no MuJoCo).

Continuous-time closed loops are linear between switching instants, so they are advanced
by the matrix exponential of the closed-loop matrix of the active graph, one sample step
at a time (exact up to rounding). The closed-loop matrix is read off the protocol
functions themselves by applying them to unit vectors, so the reference runs the same
protocol code as the MuJoCo controller. Discrete time runs the recurrence.

Example 1's robots are feedback-linearised: their ``x`` obeys the linear chain exactly and
is mapped back to joints with :func:`~mjconsensus.robot.joints_from_state` (each arm with its
own parameters when they differ). :func:`simulate_robot_ode` instead integrates the nonlinear
equations of motion with the torque law (DOP853, restarted at every switch) as an independent
check.

Arms with observers (``[sensing] measure = "link_angle"``) are no longer linear in any
coordinates (the torque is computed from the estimate), so :func:`simulate_robot_observers`
integrates the arms' equations of motion and every observer as one ODE, DOP853 at tight
tolerances, restarted at every switching instant, sampled every ``dt`` by its dense output.
Every other effect of docs/robots.md is refused (:func:`~mjconsensus.scenarios.robot_effects.reference_refusal`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from mjconsensus._util.signals import ctrl_c_flag
from mjconsensus.scenarios.robot_effects import reference_refusal
from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.gains import chain_matrices
from mjconsensus.theory.protocols import (
    apply_by_graph,
    discrete_observer_feedback,
    general_lti_feedback,
    observer_feedback,
    state_feedback,
)
from mjconsensus.theory.robot import (
    joint_accelerations,
    joints_from_state,
    linearising_torque,
    state_from_joints,
    torque_limit_reason,
)
from mjconsensus.theory.schedules import Schedule, graph_at_step, n_steps, step_segments

__all__ = [
    "MAX_VALUE",
    "cut_at_blow_up",
    "closed_loop_matrix",
    "simulate_linear",
    "simulate",
    "simulate_robot_ode",
    "simulate_robot_observers",
    "n_steps_for",
]


n_steps_for = n_steps  # the step count of a run: schedules.n_steps


def _expm(a: np.ndarray) -> np.ndarray:
    from scipy.linalg import expm  # only the exact reference needs it: a MuJoCo run does not import scipy.linalg

    return expm(a)


def closed_loop_matrix(rhs: Callable[[np.ndarray, np.ndarray], np.ndarray], dim: int, L: np.ndarray) -> np.ndarray:
    """Matrix ``M`` with ``rhs(v, L) = M v`` for a linear ``rhs`` (columns from unit vectors)."""
    return np.column_stack([rhs(e, L) for e in np.eye(dim)])


def simulate_linear(
    rhs: Callable[[np.ndarray, np.ndarray], np.ndarray], v0: np.ndarray, schedule: Schedule, n_steps: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``v(k dt)``, ``k = 0..n_steps``, of ``dv/dt = rhs(v, L_sigma(t))``.

    Returns ``(values (n_steps + 1, dim), graph_index (n_steps + 1,))``; after Ctrl-C, the
    samples computed so far (fewer rows).
    """
    v0 = np.asarray(v0, float).ravel()
    laps = schedule.laplacians()
    step_maps: dict[int, np.ndarray] = {}
    out = np.empty((n_steps + 1, v0.size))
    gidx = np.empty(n_steps + 1, dtype=int)
    out[0] = v0
    v = v0
    done = 0
    with ctrl_c_flag() as pressed:
        try:
            for a, b, g in step_segments(schedule, n_steps, dt):
                if g not in step_maps:
                    step_maps[g] = _expm(closed_loop_matrix(rhs, v0.size, laps[g]) * dt)
                P = step_maps[g]
                gidx[a:b] = g
                for k in range(a, b):
                    if pressed():
                        raise KeyboardInterrupt
                    v = P @ v
                    out[k + 1] = v
                    done = k + 1
        except KeyboardInterrupt:
            pass
    gidx[done] = graph_at_step(schedule, done, dt)  # the step that would come next
    return out[: done + 1], gidx[: done + 1]


def simulate_chain_states(gains, schedule, x0, n_steps, dt):
    """Example 1's linearised chain: ``(states (T, N, m), inputs (T, N), graph_index)``."""
    N, m = x0.shape
    A, B = chain_matrices(m)
    K1, K2 = gains.K1, gains.K2

    def rhs(v, L):
        x = v.reshape(N, m)
        return (x @ A.T + np.outer(state_feedback(x, L, K1, K2), B)).ravel()

    vals, gidx = simulate_linear(rhs, x0, schedule, n_steps, dt)
    states = vals.reshape(-1, N, m)
    u = apply_by_graph(lambda x, L: state_feedback(x, L, K1, K2), gidx, schedule.laplacians(), states)
    return states, u, gidx


def _simulate_robot(sc: RobotScenario, n_steps: int) -> Trajectory:
    refusal = reference_refusal(sc)
    if refusal is not None:
        raise refusal
    if sc.observer:
        return simulate_robot_observers(sc, n_steps)
    p = sc.arm_params
    q0 = np.asarray(sc.q0, float)
    x0 = state_from_joints(q0[:, 0], q0[:, 1], q0[:, 2], q0[:, 3], p)
    states, u, gidx = simulate_chain_states(sc.gains, sc.schedule, x0, n_steps, sc.dt)
    joints = joints_from_state(states, p)
    q1, dq1, q2, dq2 = np.moveaxis(joints, -1, 0)
    tau = linearising_torque(q1, dq1, q2, dq2, u, p)
    tr = Trajectory(np.arange(len(states)) * sc.dt, states, u, gidx, joints=joints, torques=tau)
    return _stop_at_torque_limit(sc, tr)


def _stop_at_torque_limit(sc: RobotScenario, tr: Trajectory) -> Trajectory:
    """Stop at the first sample that asks for more. MuJoCo also sees the torques of its RK4
    stages between samples, so it can stop one step earlier."""
    tau = tr.torques
    if sc.torque_limit is not None and tau is not None:
        k = _first_bad_sample(tr, (tau,), sc.torque_limit)
        if k is not None:
            tr = tr.truncated(
                k + 1,
                status="diverged",
                message=f"diverged at t = {tr.times[k]:.6g} s: "
                + torque_limit_reason(np.abs(tau[k]).max(), sc.torque_limit),
            )
    return tr


def simulate_robot_observers(
    sc: RobotScenario, n_steps: int, *, rtol: float = 1e-12, atol: float = 1e-12
) -> Trajectory:
    """Arms with link-angle observers: the equations of motion and every observer as one ODE.

    State: the joints ``(q1, dq1, q2, dq2)`` and the estimates ``s_i`` of all arms. Each arm's
    torque is :func:`~mjconsensus.theory.robot.linearising_torque` at the joints recovered from
    its estimate (:func:`~mjconsensus.theory.robot.joints_from_state`) for the protocol ``u_i``
    on the estimates, and ``ds_i/dt`` is eq. (observerprotocol) with ``y_i = q1_i``
    (:func:`~mjconsensus.theory.protocols.observer_feedback`, as the MuJoCo controllers use it).
    The estimates start at ``sc.s0``, else at ``(q1_i(0), 0, 0, 0)``. DOP853 at ``rtol``,
    ``atol``, one solve per constant-graph interval, sampled at every step ``k dt`` by the
    solver's dense output. Ctrl-C stops it between intervals (the samples so far are kept).
    """
    from scipy.integrate import solve_ivp  # only this engine needs it; keep it off the import of every run

    p = sc.arm_params
    N, dt = sc.n_agents, sc.dt
    A, B = chain_matrices(4)
    B, C = B.ravel(), np.eye(4)[0]
    if sc.K3 is None:
        raise ValueError("simulate_robot_observers: the scenario runs no observer (K3 is None)")
    K1, K2, K3 = sc.gains.K1, sc.gains.K2, np.ravel(sc.K3)
    laps = sc.schedule.laplacians()
    q0 = np.asarray(sc.q0, float)
    if sc.s0 is not None:
        s0 = np.asarray(sc.s0, float)
    else:
        s0 = np.zeros((N, 4))
        s0[:, 0] = q0[:, 0]

    def protocol(s, y, L):
        u, ds = observer_feedback(s, y, L, K1, K2, K3, A, B, C)
        q1, dq1, q2, dq2 = np.moveaxis(joints_from_state(s, p), -1, 0)
        return u, ds, linearising_torque(q1, dq1, q2, dq2, u, p)

    def rhs(_t, v, L):
        q1, dq1, q2, dq2 = v[: 4 * N].reshape(4, N)
        _, ds, tau = protocol(v[4 * N :].reshape(N, 4), q1, L)
        ddq1, ddq2 = joint_accelerations(q1, dq1, q2, dq2, tau, p)
        return np.concatenate([dq1, ddq1, dq2, ddq2, ds.ravel()])

    out = np.empty((n_steps + 1, 8 * N))
    out[0] = np.concatenate([q0.T.ravel(), s0.ravel()])
    gidx = np.empty(n_steps + 1, dtype=int)
    done, status, message = 0, "completed", ""
    with ctrl_c_flag() as pressed:
        for a, b, g in step_segments(sc.schedule, n_steps, dt):
            if pressed():
                break
            gidx[a:b] = g
            t_eval = np.arange(a + 1, b + 1) * dt
            sol = solve_ivp(rhs, (a * dt, b * dt), out[a], "DOP853", t_eval, rtol=rtol, atol=atol, args=(laps[g],))
            got = sol.y.shape[1]
            out[a + 1 : a + 1 + got] = sol.y.T
            done = a + got
            if not sol.success or got < b - a or not np.all(np.isfinite(sol.y)):
                status, message = (
                    "diverged",
                    f"diverged at t = {done * dt:.6g} s: the ODE solver stopped ({sol.message})",
                )
                break
    gidx[done] = graph_at_step(sc.schedule, done, dt)
    n = done + 1
    q = out[:n, : 4 * N].reshape(n, 4, N)
    est = out[:n, 4 * N :].reshape(n, N, 4)
    joints = np.moveaxis(q, 1, 2)
    states = state_from_joints(q[:, 0], q[:, 1], q[:, 2], q[:, 3], p)
    u = apply_by_graph(lambda s, y, L: protocol(s, y, L)[0], gidx[:n], laps, est, q[:, 0])
    tau = apply_by_graph(lambda s, y, L: protocol(s, y, L)[2], gidx[:n], laps, est, q[:, 0])
    tr = Trajectory(np.arange(n) * dt, states, u, gidx[:n], estimates=est, joints=joints, torques=tau)
    if status != "completed":
        tr = tr.truncated(n, status=status, message=message)
    return _stop_at_torque_limit(sc, tr)


def _simulate_chain(sc: ChainScenario, n_steps: int) -> Trajectory:
    x0 = np.asarray(sc.x0, float)
    N, m = x0.shape
    if not sc.observer:
        states, u, gidx = simulate_chain_states(sc.gains, sc.schedule, x0, n_steps, sc.dt)
        return Trajectory(np.arange(len(states)) * sc.dt, states, u, gidx)
    A, B = chain_matrices(m)
    B = B.ravel()
    assert sc.K3 is not None and sc.C is not None  # an observer chain has both
    K1, K2, K3, C = sc.gains.K1, sc.gains.K2, np.ravel(sc.K3), np.ravel(sc.C)

    def protocol(x, s, L):
        return observer_feedback(s, x @ C, L, K1, K2, K3, A, B, C)

    return _simulate_observer(sc, protocol, A, B, x0, np.asarray(sc.s0, float), n_steps)


def _simulate_observer(sc, protocol, A, B, x0, s0, n_steps) -> Trajectory:
    N, m = x0.shape

    def rhs(v, L):
        x, s = v[: N * m].reshape(N, m), v[N * m :].reshape(N, m)
        u, ds = protocol(x, s, L)
        return np.concatenate([(x @ A.T + np.outer(u, B)).ravel(), ds.ravel()])

    vals, gidx = simulate_linear(rhs, np.concatenate([x0.ravel(), s0.ravel()]), sc.schedule, n_steps, sc.dt)
    states = vals[:, : N * m].reshape(-1, N, m)
    est = vals[:, N * m :].reshape(-1, N, m)
    u = apply_by_graph(lambda x, s, L: protocol(x, s, L)[0], gidx, sc.schedule.laplacians(), states, est)
    return Trajectory(np.arange(len(states)) * sc.dt, states, u, gidx, estimates=est)


def _simulate_lti(sc: LTIScenario, n_steps: int) -> Trajectory:
    A, B, C = np.asarray(sc.A, float), np.ravel(sc.B), np.ravel(sc.C)
    cf = sc.canonical
    K1, K2, K3 = sc.gains.K1, sc.gains.K2, np.ravel(sc.K3)

    def protocol(x, s, L):
        return general_lti_feedback(s, x @ C, L, K1, K2, K3, A, B, C, cf.T, cf.a_g)

    return _simulate_observer(sc, protocol, A, B, np.asarray(sc.x0, float), np.asarray(sc.s0, float), n_steps)


def _simulate_discrete(sc: DiscreteScenario, n_steps: int) -> Trajectory:
    x = np.asarray(sc.x0, float)
    z = np.asarray(sc.z0, float)
    N, m = x.shape
    A, B = chain_matrices(m)
    B = B.ravel()
    C, K4, K5, K6 = np.ravel(sc.C), sc.gains.K4, sc.gains.K5, np.ravel(sc.K6)
    laps = sc.schedule.laplacians()
    states = np.empty((n_steps + 1, N, m))
    est = np.empty_like(states)
    u_all = np.empty((n_steps + 1, N))
    gidx = np.empty(n_steps + 1, dtype=int)
    n = n_steps + 1
    with ctrl_c_flag() as pressed:
        # sigma[k] for k = 0..n_steps: a long run's segments take a while to list (about 100 s for
        # 1e8 steps), and a stop meanwhile ends that at once; sample 0 is still computed and kept
        immediate, pressed.immediate = pressed.immediate, True
        try:
            if not pressed():
                for a, b, g in step_segments(sc.schedule, n_steps + 1, 1):
                    gidx[a:b] = g
        except KeyboardInterrupt:
            pass
        finally:
            pressed.immediate = immediate
        if pressed():
            gidx[0] = sc.schedule.index_at(0)
        try:
            for k in range(n_steps + 1):
                if pressed() and k > 0:
                    raise KeyboardInterrupt
                g = gidx[k]
                u, z_next = discrete_observer_feedback(z, x @ C, laps[g], K4, K5, K6, A, B, C)
                states[k], est[k], u_all[k] = x, z, u
                x, z = x @ A.T + np.outer(u, B), z_next
        except KeyboardInterrupt:
            n = k  # sample k was not completed
    return Trajectory(np.arange(n, dtype=float), states[:n], u_all[:n], gidx[:n], estimates=est[:n], discrete=True)


def simulate(scenario: Scenario, *, duration: float | None = None, dt: float | None = None) -> Trajectory:
    """Reference trajectory of any named scenario, sampled every ``dt``.

    Ctrl-C stops it: the samples computed so far come back with ``status="interrupted"``.
    """
    duration = scenario.duration if duration is None else duration
    runners: dict[type, Callable[[Any, int], Trajectory]] = {
        DiscreteScenario: _simulate_discrete,
        RobotScenario: _simulate_robot,
        ChainScenario: _simulate_chain,
        LTIScenario: _simulate_lti,
    }
    if type(scenario) not in runners:
        raise TypeError(f"unknown scenario type {type(scenario).__name__}")
    runner = runners[type(scenario)]
    if isinstance(scenario, DiscreteScenario):
        n = n_steps_for(duration, 1)
    else:
        dt = scenario.dt if dt is None else dt
        if dt != scenario.dt:
            scenario = replace(scenario, dt=dt)
        n = n_steps_for(duration, dt)
    with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is found below, not warned about
        tr = runner(scenario, n)
    if tr.status == "completed" and len(tr.times) < n + 1:
        unit = "steps" if tr.discrete else "s"
        where = f"at {tr.times[-1]:g} {unit}" if len(tr.times) else "before the first sample"
        tr = tr.truncated(len(tr.times), status="interrupted", message=f"interrupted {where}")
    # Robot arms also run in MuJoCo: the reference stops them where MuJoCo would. A linear
    # agent's values have no scale of their own, so only a non-finite one stops it.
    return cut_at_blow_up(tr, MAX_VALUE if isinstance(scenario, RobotScenario) else np.inf)


MAX_VALUE = 1e10  # MuJoCo's mjMAXVAL: beyond it MuJoCo warns BADQPOS/BADQVEL/BADCTRL and that engine stops


def _first_bad_sample(tr: Trajectory, arrays, bound: float) -> int | None:
    """The first sample where a value of ``arrays`` is not finite or exceeds ``bound`` in magnitude."""
    bad = np.zeros(len(tr.times), dtype=bool)
    for a in arrays:
        if a is not None and a.size:
            # a row's largest magnitude: NaN if the row holds a NaN, inf if an infinity
            peak = np.abs(a.reshape(len(a), -1)).max(axis=1)
            bad |= ~(np.isfinite(peak) & (peak <= bound))
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


def cut_at_blow_up(tr: Trajectory, bound: float = MAX_VALUE) -> Trajectory:
    """Stop ``tr`` where a value becomes non-finite or exceeds ``bound`` in magnitude.

    With the default, :data:`MAX_VALUE`, the criterion is MuJoCo's, so both engines call the
    same robot runs diverged. Kept are the samples before the first bad state, and the sample
    whose input (torque) is the first bad one (its state is fine), as the MuJoCo engine keeps
    the last sample it stepped from. ``status="diverged"``; an earlier stop (torque limit,
    Ctrl-C) stays if it came first. The input of the last sample is applied by no step and
    does not count.
    """
    k_state = _first_bad_sample(tr, (tr.states, tr.estimates, tr.joints), bound)
    k_input = _first_bad_sample(tr, (tr.inputs, tr.torques), bound)
    found: list[tuple[int, int, str, tuple]] = []
    if k_state is not None:
        found.append((max(k_state, 1), k_state, "state", (tr.states, tr.estimates, tr.joints)))
    if k_input is not None:
        found.append((k_input + 1, k_input, "torque" if tr.torques is not None else "input", (tr.inputs, tr.torques)))
    if not found:
        return tr
    keep, k, what, arrays = min(found, key=lambda f: (f[0], f[1]))  # a tie: the input, at the earlier sample
    if keep >= len(tr.times):  # only the last sample's input, which no step applies
        return tr
    values = np.concatenate([np.ravel(a[k]) for a in arrays if a is not None])
    how = (
        "became non-finite"
        if not np.all(np.isfinite(values))
        else f"exceeded {bound:g} in magnitude" + (" (MuJoCo's mjMAXVAL)" if bound == MAX_VALUE else "")
    )
    when = f"step {k}" if tr.discrete else f"t = {tr.times[k]:.6g} s"
    return tr.truncated(keep, status="diverged", message=f"diverged at {when}: the {what} {how}")


def simulate_robot_ode(
    sc: RobotScenario, *, duration: float | None = None, rtol: float = 1e-11, atol: float = 1e-11
) -> tuple[np.ndarray, np.ndarray]:
    """Nonlinear equations of motion under the torque law, DOP853 restarted at every switch.

    Returns ``(switch_times (K+1,), joints at those times (K+1, N, 4))``.
    """
    from scipy.integrate import solve_ivp  # only this check needs it; keep it off the import of every run

    duration = sc.duration if duration is None else duration
    p = sc.arm_params
    K1, K2 = sc.gains.K1, sc.gains.K2
    laps = sc.schedule.laplacians()
    N = sc.n_agents

    def rhs(_t, y, L):
        q1, dq1, q2, dq2 = y.reshape(4, N)
        x = state_from_joints(q1, dq1, q2, dq2, p)
        u = state_feedback(x, L, K1, K2)
        tau = linearising_torque(q1, dq1, q2, dq2, u, p)
        ddq1, ddq2 = joint_accelerations(q1, dq1, q2, dq2, tau, p)
        return np.concatenate([dq1, ddq1, dq2, ddq2])

    y = np.asarray(sc.q0, float).T.ravel()
    times, out = [0.0], [y.reshape(4, N).T.copy()]
    for iv in sc.schedule.intervals(duration):
        t1 = min(iv.stop, duration)
        sol = solve_ivp(rhs, (iv.start, t1), y, method="DOP853", rtol=rtol, atol=atol, args=(laps[iv.index],))
        if not sol.success:
            raise RuntimeError(f"ODE solver failed at t = {iv.start}: {sol.message}")
        y = sol.y[:, -1]
        times.append(t1)
        out.append(y.reshape(4, N).T.copy())
    return np.array(times), np.stack(out)
