"""Duan's fully-actuated-system approach (FASA): parametric pole placement for x^(r) = u (eq. 8–15).

An r-th order fully actuated system ``E x^(r) = f + B u`` (eq. 8) with ``det B ≠ 0`` (eq. 9) is put
in closed loop by ``u = -B^{-1} (A_{0..r-1} x^{(0..r-1)} + f)`` (eq. 10), which leaves the linear
system ``x^(r) = -A_0 x - A_1 x' - ... - A_{r-1} x^(r-1)``, i.e. the first-order system of eq. (11)
with the block-companion matrix Φ. Choosing a parameter matrix F (mr × mr) and a free matrix
Z (m × mr) with ``V(Z, F) = [Z; Z F; ...; Z F^{r-1}]`` (eq. 12) nonsingular and F Hurwitz (eq. 15),
the gains ``A = -Z F^r V^{-1}`` (eq. 14) give ``Φ = V F V^{-1}`` (eq. 13): the closed loop has
exactly the eigenvalues of F.

The paper (section III.B) uses r = 2, ``F = diag(κ_1 .. κ_2m)`` and ``Z = [I I]``, so coordinate i
gets the two poles (κ_i, κ_{i+m}) and eq. (14) reduces to
``A_0 = diag(κ_i κ_{i+m})``, ``A_1 = -diag(κ_i + κ_{i+m})`` — :func:`paper_design`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vffasa.errors import PoleError
from vffasa.paper import POLES

__all__ = [
    "PAPER_POLES",
    "FASADesign",
    "SecondOrderDesign",
    "V",
    "check_poles",
    "closed_loop_matrix",
    "default_poles",
    "design",
    "paper_design",
    "split_gains",
]

#: The paper's 16 poles [1/s] (:data:`vffasa.paper.POLES`): ``F = diag(PAPER_POLES)``.
PAPER_POLES: np.ndarray = POLES

#: Largest condition number of V(Z, F) accepted as nonsingular (eq. 15).
V_CONDITION_LIMIT = 1e12


@dataclass(frozen=True)
class FASADesign:
    """A general FASA design of order r for m coordinates (eq. 12–14).

    Attributes:
        F: Parameter matrix (mr, mr) whose eigenvalues are the closed-loop poles [1/s].
        Z: Free parameter matrix (m, mr).
        V: ``V(Z, F)`` (mr, mr) of eq. (12).
        A: Gain matrix ``[A_0 ... A_{r-1}] = -Z F^r V^{-1}`` (m, mr) of eq. (14), [1/s^(r-i)] for
            block i.
        poles: Eigenvalues of F (mr,).
    """

    F: np.ndarray
    Z: np.ndarray
    V: np.ndarray
    A: np.ndarray
    poles: np.ndarray

    @property
    def m(self) -> int:
        """Number of coordinates."""
        return int(self.Z.shape[0])

    @property
    def order(self) -> int:
        """System order r."""
        return int(self.F.shape[0] // self.Z.shape[0])

    @property
    def gains(self) -> tuple[np.ndarray, ...]:
        """The blocks ``(A_0, ..., A_{r-1})``, each (m, m) (eq. 10)."""
        return split_gains(self.A, self.order)

    @property
    def closed_loop(self) -> np.ndarray:
        """Φ (mr, mr) of eq. (11) built from :attr:`A`."""
        return closed_loop_matrix(self.A, self.order)


@dataclass(frozen=True)
class SecondOrderDesign:
    """The paper's choice: r = 2, ``F = diag(κ_1..κ_2m)``, ``Z = [I I]`` (section III.B).

    The closed loop of coordinate i is ``ë_i + A1_i ė_i + A0_i e_i = 0`` with the roots
    κ_i and κ_{i+m}.

    Attributes:
        poles: The 2m poles [1/s]: κ_1..κ_m, then κ_{m+1}..κ_2m.
        A0: Diagonal of A_0 = diag(κ_i κ_{i+m}) (m,) [1/s²].
        A1: Diagonal of A_1 = -diag(κ_i + κ_{i+m}) (m,) [1/s].
    """

    poles: np.ndarray
    A0: np.ndarray
    A1: np.ndarray

    @property
    def m(self) -> int:
        """Number of coordinates."""
        return int(self.A0.shape[0])

    @property
    def pairs(self) -> np.ndarray:
        """The poles of each coordinate (m, 2): (κ_i, κ_{i+m})."""
        return np.stack([self.poles[: self.m], self.poles[self.m :]], axis=1)

    @property
    def natural_frequency(self) -> np.ndarray:
        """ω_n = sqrt(A0) (m,) [rad/s]."""
        return np.sqrt(self.A0)

    @property
    def damping_ratio(self) -> np.ndarray:
        """ζ = A1 / (2 ω_n) (m,); ≥ 1 for two real poles."""
        return self.A1 / (2.0 * np.sqrt(self.A0))

    def general(self) -> FASADesign:
        """The same design through the general formulas (eq. 12–14) with Z = [I I]."""
        m = self.m
        return design(np.hstack([np.eye(m), np.eye(m)]), np.diag(self.poles))


def _square(name: str, X: np.ndarray) -> None:
    if X.ndim != 2 or X.shape[0] != X.shape[1]:
        raise PoleError(f"{name} has shape {X.shape}; expected a square matrix")


def V(Z: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``V(Z, F) = [Z; Z F; ...; Z F^{r-1}]`` (eq. 12).

    Args:
        Z: Free parameter matrix (m, mr).
        F: Parameter matrix (mr, mr). The order r is ``mr / m``.

    Returns:
        V (mr, mr).

    Raises:
        PoleError: Shapes that do not fit (mr not a multiple of m, Z not m × mr).
    """
    Z = np.asarray(Z)
    F = np.asarray(F)
    _square("F", F)
    if Z.ndim != 2 or Z.shape[1] != F.shape[0] or Z.shape[0] == 0 or F.shape[0] % Z.shape[0]:
        raise PoleError(
            f"Z has shape {Z.shape} and F {F.shape}; expected Z (m, m r) and F (m r, m r)"
        )
    r = F.shape[0] // Z.shape[0]
    blocks = [Z]
    for _ in range(r - 1):
        blocks.append(blocks[-1] @ F)
    return np.vstack(blocks)


def check_poles(F: np.ndarray) -> np.ndarray:
    """Check the stability condition of eq. (15): every eigenvalue of F has a negative real part.

    Args:
        F: Parameter matrix (mr, mr).

    Returns:
        The eigenvalues of F (for a diagonal F, its diagonal in order).

    Raises:
        PoleError: A non-finite F or an eigenvalue with Re λ ≥ 0; ``index`` and ``pole`` name the
            first offending one.
    """
    F = np.asarray(F)
    _square("F", F)
    if not np.all(np.isfinite(F)):
        raise PoleError("F has non-finite entries; expected finite poles")
    lam = np.diag(F).copy() if np.count_nonzero(F - np.diag(np.diag(F))) == 0 else None
    if lam is None:
        lam = np.linalg.eigvals(F)
    bad = np.flatnonzero(np.real(lam) >= 0.0)
    if bad.size:
        i = int(bad[0])
        raise PoleError(
            f"pole {i} of F is {lam[i]}, not in the open left half plane; eq. (15) needs "
            "Re λ(F) < 0 for every pole",
            index=i,
            pole=complex(lam[i]) if np.iscomplexobj(lam) else float(lam[i]),
        )
    return lam


def split_gains(A: np.ndarray, order: int) -> tuple[np.ndarray, ...]:
    """Split ``[A_0 ... A_{r-1}]`` (m, mr) into its r blocks (m, m)."""
    A = np.asarray(A)
    m = A.shape[0]
    if A.ndim != 2 or A.shape[1] != m * order:
        raise PoleError(f"A has shape {A.shape}; expected (m, m r) with r = {order}")
    return tuple(A[:, i * m : (i + 1) * m] for i in range(order))


def closed_loop_matrix(
    A: np.ndarray | Sequence[np.ndarray], order: int | None = None
) -> np.ndarray:
    """The closed-loop matrix Φ of eq. (11) for ``x^(r) = -Σ A_i x^(i)``.

    Φ is block companion: identity blocks on the super-diagonal and ``-A_0 ... -A_{r-1}`` in the
    last block row (the paper prints the last entry without its minus sign; the law of eq. 10
    gives it one).

    Args:
        A: ``[A_0 ... A_{r-1}]`` as one (m, mr) matrix, or the sequence of its blocks.
        order: r, needed when A is one matrix (default: ``A.shape[1] // A.shape[0]``).

    Returns:
        Φ (mr, mr).
    """
    if isinstance(A, np.ndarray):
        r = order if order is not None else A.shape[1] // A.shape[0]
        blocks = split_gains(A, r)
    else:
        blocks = tuple(np.asarray(b) for b in A)
    r = len(blocks)
    m = blocks[0].shape[0]
    dtype = np.result_type(*blocks)
    phi = np.zeros((m * r, m * r), dtype=dtype)
    for i in range(r - 1):
        phi[i * m : (i + 1) * m, (i + 1) * m : (i + 2) * m] = np.eye(m)
    for i, b in enumerate(blocks):
        phi[(r - 1) * m :, i * m : (i + 1) * m] = -b
    return phi


def design(Z: np.ndarray, F: np.ndarray) -> FASADesign:
    """FASA gains ``A = -Z F^r V^{-1}`` (eq. 14) after checking eq. (15).

    Args:
        Z: Free parameter matrix (m, mr).
        F: Parameter matrix (mr, mr), the desired closed-loop poles as its eigenvalues [1/s].

    Returns:
        The design, with ``Φ(A) = V F V^{-1}`` (eq. 13).

    Raises:
        PoleError: An unstable pole, or V(Z, F) singular (condition number above
            :data:`V_CONDITION_LIMIT`); for a singular V the message names a repeated pole when F
            has one (e.g. two equal poles in one pair with Z = [I I]).
    """
    F = np.asarray(F)
    Z = np.asarray(Z)
    poles = check_poles(F)
    Vm = V(Z, F)
    if not np.all(np.isfinite(Z)):
        raise PoleError("Z has non-finite entries")
    cond = np.linalg.cond(Vm)
    if not np.isfinite(cond) or cond > V_CONDITION_LIMIT:
        index, pole = -1, None
        for i in range(poles.shape[0]):
            same = np.flatnonzero(np.abs(poles - poles[i]) <= 1e-9 * max(1.0, abs(poles[i])))
            if same.size > 1:
                index, pole = int(same[1]), poles[same[1]]
                break
        detail = (
            f": pole {index} ({pole}) repeats an earlier pole, and Z does not separate them"
            if index >= 0
            else ""
        )
        raise PoleError(
            f"V(Z, F) is singular (condition number {cond:.3g}){detail}; eq. (15) needs "
            "det V(Z, F) ≠ 0 — choose distinct poles or another Z",
            index=index,
            pole=None if pole is None else complex(pole),
        )
    r = F.shape[0] // Z.shape[0]
    A = -np.linalg.solve(Vm.T, (Z @ np.linalg.matrix_power(F, r)).T).T
    if np.iscomplexobj(A) and np.max(np.abs(A.imag)) <= 1e-12 * max(1.0, np.max(np.abs(A))):
        A = A.real.copy()
    return FASADesign(F=F, Z=Z, V=Vm, A=A, poles=poles)


def paper_design(
    poles: Sequence[complex] | np.ndarray, names: Sequence[str] | None = None
) -> SecondOrderDesign:
    """The paper's design from 2m poles: diagonal F, Z = [I I], r = 2 (section III.B).

    Coordinate i gets the pair (κ_i, κ_{i+m}), hence ``A0_i = κ_i κ_{i+m}`` and
    ``A1_i = -(κ_i + κ_{i+m})`` (eq. 14). A pair is either two real poles or a complex-conjugate
    pair (an underdamped coordinate); both give real gains.

    Args:
        poles: κ_1..κ_2m [1/s], e.g. :data:`PAPER_POLES`.
        names: Coordinate names for messages (default: "coordinate i").

    Returns:
        The gains A0, A1 as diagonals.

    Raises:
        PoleError: An odd or empty pole list, a non-finite or unstable pole (Re κ ≥ 0), a pair of
            equal poles (V(Z, F) singular with Z = [I I]), or a complex pole without its
            conjugate as partner.
    """
    k = np.asarray(poles)
    if k.ndim != 1 or k.shape[0] == 0 or k.shape[0] % 2:
        raise PoleError(
            f"got {k.shape} poles; expected an even number 2m of poles, (κ_i, κ_i+m) for "
            "coordinate i"
        )
    if not np.iscomplexobj(k):
        k = k.astype(float)
    m = k.shape[0] // 2

    def label(i: int) -> str:
        j = i % m
        return (
            f"coordinate {names[j]!r}"
            if names is not None and j < len(names)
            else f"coordinate {j}"
        )

    for i, kappa in enumerate(k):
        if not np.isfinite(kappa):
            raise PoleError(f"pole {i} ({label(i)}) is {kappa}; expected a finite pole", i, kappa)
        if np.real(kappa) >= 0.0:
            raise PoleError(
                f"pole {i} ({label(i)}) is {kappa}, not in the open left half plane; eq. (15) "
                "needs Re κ < 0",
                i,
                complex(kappa) if np.iscomplexobj(k) else float(kappa),
            )
    k1, k2 = k[:m], k[m:]
    for i in range(m):
        a, b = k1[i], k2[i]
        if abs(a - b) <= 1e-9 * max(1.0, abs(a)):
            raise PoleError(
                f"pole {i + m} ({b}) equals pole {i} ({a}) of the same pair ({label(i)}): with "
                "Z = [I I], V(Z, F) is singular (eq. 15); choose two distinct poles",
                i + m,
                complex(b) if np.iscomplexobj(k) else float(b),
            )
        if (np.imag(a) != 0.0 or np.imag(b) != 0.0) and abs(a - np.conj(b)) > 1e-12 * max(
            1.0, abs(a)
        ):
            raise PoleError(
                f"poles {i} ({a}) and {i + m} ({b}) of {label(i)} are complex but not conjugate; "
                "expected two real poles or a conjugate pair, so that the gains are real",
                i + m,
                complex(b),
            )
    A0 = np.real(k1 * k2).astype(float)
    A1 = -np.real(k1 + k2).astype(float)
    out = k.copy()
    out.setflags(write=False)
    A0.setflags(write=False)
    A1.setflags(write=False)
    return SecondOrderDesign(poles=out, A0=A0, A1=A1)


def default_poles(n_torso: int) -> np.ndarray:
    """Default poles for a robot with ``n_torso`` torso joints (2 (6 + n_torso) poles) [1/s].

    The six base coordinates get the paper's base pole pairs; torso joint j gets the paper's torso
    pair j mod 2 (front pair for even j, rear pair for odd j). ``default_poles(2)`` is
    :data:`PAPER_POLES`; ``n_torso = 0`` (solo12, go2) and ``n_torso = 16`` work alike.

    Args:
        n_torso: Number of torso joints (≥ 0).

    Returns:
        κ_1..κ_m then κ_{m+1}..κ_2m, m = 6 + n_torso.

    Raises:
        PoleError: A negative ``n_torso``.
    """
    if int(n_torso) != n_torso or n_torso < 0:
        raise PoleError(f"n_torso is {n_torso}; expected a non-negative integer")
    n = int(n_torso)
    first, second = PAPER_POLES[:8], PAPER_POLES[8:]
    torso = [j % 2 for j in range(n)]
    return np.concatenate([first[:6], first[6:][torso], second[:6], second[6:][torso]]).astype(
        float
    )
