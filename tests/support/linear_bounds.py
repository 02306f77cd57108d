"""Test helpers: closed loops written as the paper's Kronecker formulas, and error bounds.

Nothing here calls the package's protocol or simulation code, so the tests can compare
the package against it. Stacked vectors are agent-major: ``v = (x_1, ..., x_N)``, which is
``x.ravel()`` for an ``(N, m)`` array.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy.linalg import expm

EPS = np.finfo(float).eps


def lap(weights: np.ndarray) -> np.ndarray:
    """``L[i, i] = sum_j alpha^{ij}``, ``L[i, j] = -alpha^{ij}`` written out from docs/paper.md."""
    w = np.asarray(weights, float)
    n = w.shape[0]
    L = -w.copy()
    for i in range(n):
        L[i, i] = sum(w[i, j] for j in range(n) if j != i)
    return L


def weights_from_edges(n: int, edges) -> np.ndarray:
    """Paper numbering, ``(i, j)`` means ``i <- j``, weight 1."""
    w = np.zeros((n, n))
    for i, j in edges:
        w[i - 1, j - 1] += 1.0
    return w


def to_networkx(weights: np.ndarray) -> nx.DiGraph:
    """Edge ``j -> i`` wherever ``weights[i, j] > 0``."""
    w = np.asarray(weights)
    g = nx.DiGraph()
    g.add_nodes_from(range(w.shape[0]))
    for i, j in zip(*np.nonzero(w > 0)):
        g.add_edge(int(j), int(i), weight=float(w[i, j]))
    return g


def nx_roots(weights: np.ndarray) -> list[int]:
    g = to_networkx(weights)
    n = g.number_of_nodes()
    return [r for r in g.nodes if len(nx.descendants(g, r)) == n - 1]


def min_window_bruteforce(seq, weight_list, *, cyclic: bool) -> int | None:
    """Smallest k such that every k consecutive entries of ``seq`` give a union with a root."""
    n_seq = len(seq)
    for k in range(1, n_seq + 1):
        starts = range(n_seq) if cyclic else range(n_seq - k + 1)
        if all(nx_roots(sum(weight_list[seq[(s + j) % n_seq]] for j in range(k))) for s in starts):
            return k
    return None


# --- closed loops as Kronecker formulas ------------------------------------------------


def chain_closed_loop(L, A, B, K1, K2) -> np.ndarray:
    """Eq. tmp4: ``I_N (x) (A + B K1) - L (x) (B K2)``."""
    N = L.shape[0]
    B = np.asarray(B, float).reshape(-1, 1)
    return np.kron(np.eye(N), A + B @ K1[None]) - np.kron(L, B @ K2[None])


def _observer_blocks(N, A, B, C, K3, F):
    """``(x, s)`` loop for ``u = F s`` and ``ds = (A + K3 C) s + B u - K3 C x``."""
    I = np.eye(N)
    B = np.asarray(B, float).reshape(-1, 1)
    BF = np.kron(I, B) @ F
    K3C = np.outer(K3, C)
    top = np.hstack([np.kron(I, A), BF])
    bottom = np.hstack([-np.kron(I, K3C), np.kron(I, A + K3C) + BF])
    return np.vstack([top, bottom])


def observer_closed_loop(L, A, B, C, K1, K2, K3) -> np.ndarray:
    """Eq. observerprotocol: ``u = (I (x) K1 - L (x) K2) s``."""
    N = L.shape[0]
    return _observer_blocks(N, A, B, C, K3, np.kron(np.eye(N), K1[None]) - np.kron(L, K2[None]))


def lti_closed_loop(L, A, B, C, K1, K2, K3, T, a_g) -> np.ndarray:
    """Eq. tmp7 with ``T`` (docs/paper.md): ``u = (I (x) (K1 - a_g^T) T - L (x) K2 T) s``."""
    N = L.shape[0]
    F = np.kron(np.eye(N), ((K1 - a_g) @ T)[None]) - np.kron(L, (K2 @ T)[None])
    return _observer_blocks(N, A, B, C, K3, F)


def discrete_closed_loop(L, A, B, C, K4, K5, K6) -> np.ndarray:
    """Eq. discreteobserverprotocol, one step: ``u = (I (x) K4 - S (x) K5) z``,
    ``S = (I + D)^{-1} L`` with ``D`` the in-degree matrix."""
    N = L.shape[0]
    S = np.linalg.solve(np.eye(N) + np.diag(np.diag(L)), L)
    return _observer_blocks(N, A, B, C, K6, np.kron(np.eye(N), K4[None]) - np.kron(S, K5[None]))


# --- exact periodic prediction and its error bound -------------------------------------


@dataclass
class PeriodicPrediction:
    """``v(n_steps)`` of a periodic switched linear system against its exact limit.

    Attributes:
      v_end: ``P^n v0`` (independent exact value at the end).
      v_inf: ``P_inf v0`` with ``P_inf = lim P^k`` (repeated squaring of the period map).
      transient: ``||(P^n - P_inf) v0||_inf``, how far the end still is from the limit.
      rounding: bound on the float64 error of a step-by-step simulation of ``n_steps`` steps
        (each step's matrix-vector product and matrix exponential error, at most a few
        ``dim * eps * ||P_k|| ||v_k||``, propagated by the worst later product of steps).
    """

    v_end: np.ndarray
    v_inf: np.ndarray
    transient: float
    rounding: float

    @property
    def tol(self) -> float:
        return self.transient + self.rounding


def periodic_prediction(
    loops: list[np.ndarray],
    order: list[int],
    steps_per_dwell: int,
    n_steps: int,
    v0: np.ndarray,
    *,
    dt: float | None,
    v_scale: float | None = None,
) -> PeriodicPrediction:
    """Exact reference for a periodic schedule.

    ``loops[g]`` is the closed-loop matrix of graph ``g``: continuous-time (stepped by
    ``expm(M dt)``) if ``dt`` is given, else the discrete one-step matrix. ``order`` is the
    graph sequence of one period, each held ``steps_per_dwell`` steps. ``n_steps`` must be
    whole periods. ``v_scale`` is the largest ``||v_k||_inf`` along the run (default: of v0).
    """
    step = [expm(M * dt) if dt is not None else np.asarray(M, float) for M in loops]
    per_period = steps_per_dwell * len(order)
    if n_steps % per_period:
        raise ValueError("n_steps must be whole periods")
    dim = v0.size
    seq = [g for g in order for _ in range(steps_per_dwell)]
    P = np.eye(dim)
    for g in seq:
        P = step[g] @ P
    n_periods = n_steps // per_period
    Pn = np.linalg.matrix_power(P, n_periods)
    # P^(2^k) by squaring; keep the iterate that changed least. Not further: the
    # eigenvalue 1 is 1 + O(eps) in floating point, and (1 + eps)^(2^k) drifts.
    Q, best, best_change = P.copy(), None, np.inf
    for _ in range(40):
        nxt = Q @ Q
        change = np.abs(nxt - Q).max()
        if change < best_change:
            best, best_change = nxt, change
        Q = nxt
        if not np.all(np.isfinite(Q)):
            break
    if best_change > 1e-8 * max(1.0, np.abs(best).max()):
        raise AssertionError(f"period map powers do not converge (change {best_change:g}): no limit to compare with")
    Pinf = best
    # Worst propagation of an error injected at any step: max over suffix products.
    full = seq * n_periods
    G, R = 1.0, np.eye(dim)
    for g in reversed(full):
        R = R @ step[g]
        G = max(G, np.abs(R).sum(axis=1).max())
    p_norm = max(np.abs(S).sum(axis=1).max() for S in step)
    scale = np.abs(v0).max() if v_scale is None else v_scale
    rounding = 4 * dim * EPS * G * n_steps * p_norm * scale
    # Rounding of P_inf itself, measured by how far it is from a fixed point of P.
    rounding += np.abs(Pinf @ P - Pinf).sum(axis=1).max() * np.abs(v0).max()
    v_end, v_inf = Pn @ v0, Pinf @ v0
    return PeriodicPrediction(v_end, v_inf, float(np.abs(v_end - v_inf).max()), float(rounding))
