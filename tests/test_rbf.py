"""RBF basis (13) and centre grids."""

import numpy as np

from heli_control.irlc_kernel import _gaussians
from heli_control.rbf import grid_centres


def test_grid_shape_and_span():
    c = grid_centres((4, 2, 1), (1.0, 0.5, 3.0))
    assert c.shape == (8, 3)
    assert set(np.round(c[:, 0], 6)) == {-1.0, -0.333333, 0.333333, 1.0}
    assert set(c[:, 1]) == {-0.5, 0.5} and set(c[:, 2]) == {0.0}


def test_basis_is_eq13():
    rng = np.random.default_rng(0)
    c = rng.uniform(-1, 1, (50, 4))
    out = np.zeros(50)
    for _ in range(10):
        x = rng.uniform(-1, 1, 4)
        _gaussians(x, c, 1.0 / 0.49, out)
        np.testing.assert_allclose(out, np.exp(-np.sum((x - c) ** 2, axis=1) / 0.49), rtol=1e-12)
    _gaussians(c[3], c, 1.0 / 0.49, out)
    assert out[3] == 1.0
