"""The paper's four consensus protocols, vectorised over agents.

Arrays: ``x``, ``s``, ``z`` are ``(N, m)`` (one row per agent), or ``(T, N, m)`` for ``T``
samples under the same graph; ``L`` is the ``(N, N)`` Laplacian of the active graph (dense or
scipy.sparse); ``y`` is ``(N,)`` or ``(T, N)``.
``sum_j alpha^{ij} K (x_i - x_j)`` is row ``i`` of ``L (x K^T)``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

Laplacian = Any  # an (N, N) Laplacian: a dense numpy array or a scipy.sparse matrix

__all__ = [
    "state_feedback",
    "observer_feedback",
    "observer_derivative",
    "general_lti_feedback",
    "discrete_observer_feedback",
    "normalized_laplacian",
    "apply_by_graph",
]


def _coupling(L: Laplacian, v: np.ndarray) -> np.ndarray:
    """``L v`` for ``v`` of shape ``(N,)`` or ``(T, N)`` (a batch of samples)."""
    return (L @ v.T).T


def _observer_step(s: np.ndarray, u: ArrayLike, y: ArrayLike, A, B: ArrayLike, C, K) -> np.ndarray:
    """``(A + K C) s_i + B u_i - K y_i`` for every agent (and sample): the observers' right-hand
    side in continuous time, their next estimate in discrete time.

    Written ``A s_i + K (C s_i - y_i) + B u_i``: the output error is formed first, so that a
    converged estimate does not lose digits to ``K C s_i - K y_i``."""
    innovation = s @ np.ravel(C) - np.asarray(y)
    return s @ np.asarray(A).T + innovation[..., None] * np.ravel(K) + np.asarray(u)[..., None] * np.ravel(B)


def observer_derivative(
    s: np.ndarray, u: ArrayLike, y: ArrayLike, K3: ArrayLike, A: ArrayLike, B: ArrayLike, C: ArrayLike
) -> np.ndarray:
    """The observer of eq. (observerprotocol) alone: ``ds_i/dt = (A + K3 C) s_i + B u_i - K3 y_i``.

    ``s`` is ``(..., m)``, ``u`` and ``y`` are ``(...)``; returns ``(..., m)``. The arms' controllers
    use it with their own ``u`` (which a real network or a delay makes differ from
    :func:`observer_feedback`'s).
    """
    return _observer_step(s, u, y, A, B, C, K3)


def state_feedback(x: np.ndarray, L: Laplacian, K1: np.ndarray, K2: np.ndarray) -> np.ndarray:
    """Eq. (protocol): ``u_i = K1 x_i - sum_j alpha^{ij} K2 (x_i - x_j)``.

    ``x`` is ``(N, m)``, or ``(T, N, m)`` for ``T`` samples under the same graph; returns
    ``(N,)`` or ``(T, N)``.
    """
    xbar = x @ K2  # (N,) or (T, N): the first-order variables of eq. tmp5
    return x @ K1 - _coupling(L, xbar)


def observer_feedback(
    s: np.ndarray,
    y: ArrayLike,
    L: Laplacian,
    K1: np.ndarray,
    K2: np.ndarray,
    K3: np.ndarray,
    A: np.ndarray,
    B: ArrayLike,
    C: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (observerprotocol): input and observer derivative.

    ``u_i = K1 s_i - sum_j alpha^{ij} K2 (s_i - s_j)``,
    ``ds_i/dt = (A + K3 C) s_i + B u_i - K3 y_i``. ``K3`` is ``(m,)``, ``C`` is ``(m,)``.
    Returns ``(u (N,), ds (N, m))``.
    """
    u = state_feedback(s, L, K1, K2)
    ds = _observer_step(s, u, y, A, B, C, K3)
    return u, ds


def general_lti_feedback(
    s: np.ndarray,
    y: ArrayLike,
    L: Laplacian,
    K1: np.ndarray,
    K2: np.ndarray,
    K3: np.ndarray,
    A: np.ndarray,
    B: ArrayLike,
    C: np.ndarray,
    T: np.ndarray,
    a_g: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (tmp7), corrected as docs/paper.md says: the estimate is mapped with ``T`` (z = T x).

    ``u_i = -a_g^T T s_i + K1 T s_i - sum_j alpha^{ij} K2 T (s_i - s_j)``,
    ``ds_i/dt = (A + K3 C) s_i + B u_i - K3 y_i``. Returns ``(u (N,), ds (N, m))``.
    """
    zs = s @ T.T
    u = zs @ (K1 - a_g) - _coupling(L, zs @ K2)
    ds = _observer_step(s, u, y, A, B, C, K3)
    return u, ds


def normalized_laplacian(L: Laplacian) -> Laplacian:
    """The paper's ``S[k]``: row ``i`` of ``L`` divided by ``1 + sum_j alpha^{ij}`` (= ``1 + L[i, i]``).

    ``L`` is ``(N, N)``, a dense array or a scipy.sparse matrix; the result is of the same kind
    (sparse in CSR format).
    """
    sp = sys.modules.get("scipy.sparse")  # a sparse L exists only once scipy.sparse is imported: no import here
    if sp is not None and sp.issparse(L):
        scale = 1.0 / (1.0 + L.diagonal().astype(float))
        return sp.csr_matrix(sp.diags(scale) @ L.astype(float))
    L = np.asarray(L, float)
    return L / (1.0 + np.diag(L))[:, None]


def discrete_observer_feedback(
    z: np.ndarray,
    y: ArrayLike,
    L: Laplacian,
    K4: np.ndarray,
    K5: np.ndarray,
    K6: np.ndarray,
    A: np.ndarray,
    B: ArrayLike,
    C: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (discreteobserverprotocol): input and the next estimate.

    ``u_i[k] = K4 z_i - (1 + sum_j alpha^{ij})^{-1} sum_j alpha^{ij} K5 (z_i - z_j)``,
    ``z_i[k+1] = (A + K6 C) z_i + B u_i - K6 y_i``. Returns ``(u (N,), z_next (N, m))``.
    """
    u = z @ K4 - _coupling(normalized_laplacian(L), z @ K5)
    z_next = _observer_step(z, u, y, A, B, C, K6)
    return u, z_next


def apply_by_graph(
    fn: Callable[..., np.ndarray], graph_index: np.ndarray, laplacians: Sequence[Laplacian], *samples: np.ndarray
) -> np.ndarray:
    """``fn(*samples_t, L_sigma(t))`` for every sample ``t``, one batched call per graph.

    ``samples`` are ``(T, ...)`` arrays; ``fn`` takes them batched with the Laplacian last and
    returns ``(T_g, ...)``. Used to compute the recorded inputs of whole trajectories.
    """
    out = None
    for g, L in enumerate(laplacians):
        sel = np.asarray(graph_index) == g
        if not sel.any():
            continue
        part = fn(*(a[sel] for a in samples), L)
        if out is None:
            out = np.empty((len(graph_index), *part.shape[1:]), dtype=part.dtype)
        out[sel] = part
    assert out is not None, "no sample is under any graph"
    return out
