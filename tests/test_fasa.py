"""FASA design (eq. 11-15): closed-loop eigenvalues, the paper's choice, pole checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from vffasa import fasa
from vffasa.errors import PoleError, VFFASAError


def _random_stable_F(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A non-diagonal F = S Λ S⁻¹ with one complex pair; returns F and its eigenvalues."""
    lam = list(-rng.uniform(0.5, 5.0, size=n))
    blocks = np.diag(lam)
    if n >= 2:
        a, b = -rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0)
        blocks[0:2, 0:2] = [[a, b], [-b, a]]
        lam[0:2] = [a + 1j * b, a - 1j * b]
    S, _ = np.linalg.qr(rng.normal(size=(n, n)))
    S = S @ np.diag(rng.uniform(0.7, 1.4, size=n))
    return S @ blocks @ np.linalg.inv(S), np.array(lam, dtype=complex)


def _match(a: np.ndarray, b: np.ndarray) -> float:
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_closed_loop_has_the_eigenvalues_of_F(order: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 4))
    F, lam = _random_stable_F(rng, m * order)
    Z = rng.normal(size=(m, m * order))
    d = fasa.design(Z, F)
    assert d.A.shape == (m, m * order)
    assert len(d.gains) == order
    # Φ from the returned gains only, built here from eq. (11).
    phi = np.zeros((m * order, m * order))
    for i in range(order - 1):
        phi[i * m : (i + 1) * m, (i + 1) * m : (i + 2) * m] = np.eye(m)
    phi[(order - 1) * m :, :] = -d.A
    assert _match(np.linalg.eigvals(phi), lam) < 1e-9
    np.testing.assert_allclose(d.closed_loop, phi, atol=0)
    # eq. (13): Φ V = V F.
    np.testing.assert_allclose(phi @ d.V, d.V @ F, atol=1e-9)


def test_V_stacks_Z_F_powers() -> None:
    rng = np.random.default_rng(3)
    Z = rng.normal(size=(2, 6))
    F = rng.normal(size=(6, 6))
    V = fasa.V(Z, F)
    np.testing.assert_allclose(V, np.vstack([Z, Z @ F, Z @ F @ F]))


def test_paper_choice_gives_second_order_pairs() -> None:
    d = fasa.paper_design(fasa.PAPER_POLES)
    assert d.m == 8
    for i in range(8):
        # Roots of s² + A1 s + A0 are the coordinate's two poles.
        roots = np.sort(np.roots([1.0, d.A1[i], d.A0[i]]).real)
        pair = np.sort([fasa.PAPER_POLES[i], fasa.PAPER_POLES[i + 8]])
        np.testing.assert_allclose(roots, pair, rtol=1e-9)
    general = d.general()
    A0, A1 = general.gains
    np.testing.assert_allclose(A0, np.diag(d.A0), atol=1e-9)
    np.testing.assert_allclose(A1, np.diag(d.A1), atol=1e-9)


def test_paper_poles_constant() -> None:
    expected = -np.array(
        [41.13, 20.80, 32.58, 15.51, 15.21, 15.42, 30.57, 25.30]  # noqa: RUF005
        + [33.19, 27.79, 31.63, 32.13, 32.12, 32.13, 35.70, 34.82]
    )
    np.testing.assert_array_equal(fasa.PAPER_POLES, expected)
    np.testing.assert_array_equal(fasa.default_poles(2), expected)


@pytest.mark.parametrize("n_torso", [0, 1, 3, 16])
def test_default_poles_for_other_robots(n_torso: int) -> None:
    k = fasa.default_poles(n_torso)
    m = 6 + n_torso
    assert k.shape == (2 * m,)
    assert np.all(k < 0)
    d = fasa.paper_design(k)
    assert np.all(d.A0 > 0) and np.all(d.A1 > 0)
    np.testing.assert_array_equal(k[:6], fasa.PAPER_POLES[:6])
    np.testing.assert_array_equal(k[m : m + 6], fasa.PAPER_POLES[8:14])


def test_complex_conjugate_pair_is_underdamped() -> None:
    k = np.array([-3.0 + 4.0j, -2.0, -3.0 - 4.0j, -5.0])
    d = fasa.paper_design(k)
    np.testing.assert_allclose(d.A0, [25.0, 10.0])
    np.testing.assert_allclose(d.A1, [6.0, 7.0])
    assert d.damping_ratio[0] == pytest.approx(0.6)


def test_unstable_pole_is_named() -> None:
    k = fasa.PAPER_POLES.copy()
    k[5] = 0.3
    with pytest.raises(PoleError, match="pole 5") as info:
        fasa.paper_design(k)
    assert info.value.index == 5 and info.value.pole == 0.3
    with pytest.raises(PoleError, match="pole 2"):
        fasa.check_poles(np.diag([-1.0, -2.0, 0.0]))
    with pytest.raises(PoleError):
        fasa.design(np.eye(2), np.diag([-1.0, 1.0]))


def test_equal_poles_in_a_pair_make_V_singular() -> None:
    k = fasa.PAPER_POLES.copy()
    k[11] = k[3]
    with pytest.raises(PoleError, match="pole 11") as info:
        fasa.paper_design(k)
    assert info.value.index == 11
    # The same through the general formula: Z = [I I], repeated diagonal entry.
    F = np.diag([-1.0, -2.0, -1.0, -3.0])
    Z = np.hstack([np.eye(2), np.eye(2)])
    with pytest.raises(PoleError, match="singular") as info2:
        fasa.design(Z, F)
    assert info2.value.index == 2


@pytest.mark.parametrize(
    "poles",
    [[], [-1.0, -2.0, -3.0], [-1.0, np.nan], [-1.0 + 1j, -2.0 + 1j], np.zeros((2, 2))],
)
def test_bad_pole_lists(poles: object) -> None:
    with pytest.raises(VFFASAError):
        fasa.paper_design(poles)  # type: ignore[arg-type]


def test_bad_shapes() -> None:
    with pytest.raises(PoleError):
        fasa.V(np.eye(2), np.eye(3))
    with pytest.raises(PoleError):
        fasa.check_poles(np.ones((2, 3)))
    with pytest.raises(PoleError):
        fasa.default_poles(-1)
