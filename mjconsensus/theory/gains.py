"""Gain design and the algebraic conditions of the theorems.

Continuous time (Theorem 1, 2): ``K1 = (0, -a_1, ..., -a_{m-1})``, ``K2 = (a_1, ..., a_{m-1}, 1)``,
with ``s^{m-1} + a_{m-1} s^{m-2} + ... + a_1`` Hurwitz.
Discrete time: ``K4 = (b_1, b_2 - b_1, ..., b_{m-1} - b_{m-2}, 1 - b_{m-1})``,
``K5 = (b_1, ..., b_{m-1}, 1)``, with ``s^{m-1} + b_{m-1} s^{m-2} + ... + b_1`` Schur.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "chain_matrices",
    "ChainGains",
    "DiscreteGains",
    "coefficients_from_roots",
    "polynomial_roots",
    "is_hurwitz",
    "is_schur",
    "controllability_rank",
    "is_controllable",
    "is_observable",
    "is_detectable",
    "is_detectable_discrete",
    "unobservable_modes",
    "CanonicalForm",
    "canonical_transform",
]


def chain_matrices(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (shift, ones on the superdiagonal) and ``B = e_m`` of the m-th order integrator."""
    if int(m) != m or m < 2:
        raise ValueError(f"agent order m must be an integer >= 2, got {m!r}")
    m = int(m)
    return np.eye(m, k=1), np.eye(m)[:, [m - 1]]


def _as_coeffs(a: ArrayLike, name: str) -> np.ndarray:
    out = np.asarray(a, dtype=float).ravel()
    if out.size < 1:
        raise ValueError(f"{name} needs at least one coefficient (m >= 2)")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out.tolist()}")
    return out


def polynomial_roots(a: ArrayLike) -> np.ndarray:
    """Roots of ``s^{m-1} + a_{m-1} s^{m-2} + ... + a_2 s + a_1`` with ``a = (a_1, ..., a_{m-1})``."""
    coeffs = _as_coeffs(a, "a")
    return np.roots(np.concatenate([[1.0], coeffs[::-1]]))


def coefficients_from_roots(roots: Sequence[complex]) -> np.ndarray:
    """``a = (a_1, ..., a_{m-1})`` of the monic polynomial with these roots (conjugate pairs)."""
    r = np.asarray(roots, dtype=complex).ravel()
    if r.size < 1:
        raise ValueError("need at least one root")
    if not np.all(np.isfinite(r)):
        raise ValueError("roots must be finite")
    c = np.poly(r)  # [1, c_{m-2}, ..., c_0]
    if np.max(np.abs(c.imag)) > 1e-9 * max(1.0, np.max(np.abs(c))):
        raise ValueError("complex roots must come in conjugate pairs")
    return np.real(c[1:][::-1]).copy()


def is_hurwitz(a: ArrayLike, *, matrix: bool = False) -> bool:
    """Polynomial (coefficients ``a``) or, with ``matrix=True``, square matrix: all roots in Re < 0."""
    ev = np.linalg.eigvals(np.asarray(a, dtype=float)) if matrix else polynomial_roots(a)
    return bool(np.all(ev.real < 0))


def is_schur(a: ArrayLike, *, matrix: bool = False) -> bool:
    """Polynomial or (``matrix=True``) matrix: all roots strictly inside the unit circle."""
    ev = np.linalg.eigvals(np.asarray(a, dtype=float)) if matrix else polynomial_roots(a)
    return bool(np.all(np.abs(ev) < 1))


@dataclass(frozen=True, eq=False)
class ChainGains:
    """Continuous-time gains from ``a = (a_1, ..., a_{m-1})``; ``m = len(a) + 1``."""

    a: np.ndarray

    if TYPE_CHECKING:  # the constructor takes any array-like; the field holds a read-only array

        def __init__(self, a: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        a = _as_coeffs(self.a, "a")
        a.setflags(write=False)
        object.__setattr__(self, "a", a)

    @classmethod
    def from_roots(cls, roots: Sequence[complex]) -> ChainGains:
        return cls(coefficients_from_roots(roots))

    @property
    def m(self) -> int:
        return self.a.size + 1

    @property
    def K1(self) -> np.ndarray:
        return np.concatenate([[0.0], -self.a])

    @property
    def K2(self) -> np.ndarray:
        return np.concatenate([self.a, [1.0]])

    @property
    def hurwitz(self) -> bool:
        return is_hurwitz(self.a)

    def roots(self) -> np.ndarray:
        """Roots of ``s^{m-1} + a_{m-1} s^{m-2} + ... + a_1``."""
        return polynomial_roots(self.a)


@dataclass(frozen=True, eq=False)
class DiscreteGains:
    """Discrete-time gains from ``b = (b_1, ..., b_{m-1})``."""

    b: np.ndarray

    if TYPE_CHECKING:  # the constructor takes any array-like; the field holds a read-only array

        def __init__(self, b: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        b = _as_coeffs(self.b, "b")
        b.setflags(write=False)
        object.__setattr__(self, "b", b)

    @classmethod
    def from_roots(cls, roots: Sequence[complex]) -> DiscreteGains:
        return cls(coefficients_from_roots(roots))

    @classmethod
    def from_K5(cls, K5: ArrayLike) -> DiscreteGains:
        k5 = np.asarray(K5, dtype=float).ravel()
        if k5.size < 2 or k5[-1] != 1:
            raise ValueError(f"K5 must be (b_1, ..., b_{{m-1}}, 1), got {k5.tolist()}")
        return cls(k5[:-1])

    @property
    def m(self) -> int:
        return self.b.size + 1

    @property
    def K4(self) -> np.ndarray:
        return np.diff(np.concatenate([[0.0], self.b, [1.0]]))

    @property
    def K5(self) -> np.ndarray:
        return np.concatenate([self.b, [1.0]])

    @property
    def schur(self) -> bool:
        return is_schur(self.b)

    def roots(self) -> np.ndarray:
        """Roots of ``s^{m-1} + b_{m-1} s^{m-2} + ... + b_1``."""
        return polynomial_roots(self.b)


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    cols = [B]
    for _ in range(A.shape[0] - 1):
        cols.append(A @ cols[-1])
    return np.hstack(cols)


def _rank_tol(M: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(M, tol=1e-10 * max(1.0, np.abs(M).max())))


def controllability_rank(A: np.ndarray, B: np.ndarray) -> int:
    """Rank of ``[B, AB, ..., A^{m-1} B]`` (tolerance relative to its largest entry)."""
    return _rank_tol(controllability_matrix(A, B))


def is_controllable(A: np.ndarray, B: np.ndarray) -> bool:
    """``(A, B)`` controllable: the controllability matrix has full rank."""
    A = np.asarray(A, float)
    return controllability_rank(A, B) == A.shape[0]


def is_observable(A: np.ndarray, C: np.ndarray) -> bool:
    """``(A, C)`` observable: the observability matrix has full rank."""
    A = np.asarray(A, float)
    C = np.asarray(C, float).reshape(-1, A.shape[0])
    return is_controllable(A.T, C.T)


def unobservable_modes(A: np.ndarray, C: np.ndarray, *, discrete: bool = False) -> list[complex]:
    """Eigenvalues of ``A`` that ``y = C x`` cannot see and that do not decay (PBH test).

    Continuous time: modes with ``Re >= 0``; discrete time: modes with ``|lambda| >= 1``.
    ``(A, C)`` is detectable iff the list is empty.
    """
    A = np.asarray(A, float)
    C = np.asarray(C, float).reshape(-1, A.shape[0])
    unstable = (lambda lam: abs(lam) >= 1 - 1e-12) if discrete else (lambda lam: lam.real >= -1e-12)
    return [
        complex(lam)
        for lam in np.linalg.eigvals(A)
        if unstable(lam) and _rank_tol(np.vstack([A - lam * np.eye(A.shape[0]), C])) < A.shape[0]
    ]


def is_detectable(A: np.ndarray, C: np.ndarray) -> bool:
    """PBH test: every mode with Re >= 0 is observable (continuous time)."""
    return not unobservable_modes(A, C)


def is_detectable_discrete(A: np.ndarray, C: np.ndarray) -> bool:
    """PBH test: every mode with |lambda| >= 1 is observable (discrete time)."""
    return not unobservable_modes(A, C, discrete=True)


@dataclass(frozen=True, eq=False)
class CanonicalForm:
    """``z = T x`` puts a controllable single-input ``(A, B)`` in companion form.

    ``T A T^{-1}`` has ones on the superdiagonal and last row ``a_g^T``; ``T B = e_m``.
    The paper prints ``T^{-1}`` for the aircraft; the protocol maps the state with ``T``.
    """

    T: np.ndarray
    T_inv: np.ndarray
    a_g: np.ndarray


def canonical_transform(A: np.ndarray, B: np.ndarray) -> CanonicalForm:
    """Controllable canonical (Luenberger) transform of a single-input pair.

    With ``q`` the last row of the inverse controllability matrix, ``T`` has rows
    ``q, q A, ..., q A^{m-1}``; then ``T B = e_m`` and ``T A T^{-1}`` is the companion
    matrix whose last row is ``a_g = -(c_0, ..., c_{m-1})`` for
    ``det(sI - A) = s^m + c_{m-1} s^{m-1} + ... + c_0``.
    """
    A = np.asarray(A, float)
    m = A.shape[0]
    if A.shape != (m, m):
        raise ValueError(f"A must be square, got shape {A.shape}")
    B = np.asarray(B, float).reshape(-1)
    if B.shape != (m,):
        raise ValueError(f"B must have {m} entries (single input), got shape {B.shape}")
    if not is_controllable(A, B):
        raise ValueError("(A, B) is not controllable: no canonical transform exists")
    Wc = controllability_matrix(A, B)
    q = np.linalg.solve(Wc.T, np.eye(m)[:, -1])  # last row of Wc^{-1}
    rows = [q]
    for _ in range(m - 1):
        rows.append(rows[-1] @ A)
    T = np.vstack(rows)
    T_inv = np.linalg.inv(T)
    a_g = (T @ A @ T_inv)[-1].copy()
    return CanonicalForm(T, T_inv, a_g)
