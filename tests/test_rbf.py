"""RBF basis (13) and centre grids."""

import numpy as np

from heli_control.rbf import RBFBasis, grid_centres


def test_grid_shape_and_span():
    c = grid_centres((4, 2, 1), (1.0, 0.5, 3.0))
    assert c.shape == (8, 3)
    assert set(np.round(c[:, 0], 6)) == {-1.0, -0.333333, 0.333333, 1.0}
    assert set(c[:, 1]) == {-0.5, 0.5} and set(c[:, 2]) == {0.0}


def test_basis_is_eq13():
    rng = np.random.default_rng(0)
    c = rng.uniform(-1, 1, (50, 4))
    b = RBFBasis(c, width=0.7)
    for _ in range(10):
        x = rng.uniform(-1, 1, 4)
        np.testing.assert_allclose(b(x), np.exp(-np.sum((x - c) ** 2, axis=1) / 0.49), rtol=1e-12)
    assert b(c[3])[3] == 1.0 or abs(b(c[3])[3] - 1.0) < 1e-12
