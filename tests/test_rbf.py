"""RBF basis (13) and centre grids."""

import math

import numpy as np

from heli_control.irlc_kernel import _gaussians4, _gaussians6
from heli_control.rbf import grid_centres, grid_table


def test_grid_shape_and_span():
    c = grid_centres((4, 2, 1), (1.0, 0.5, 3.0))
    assert c.shape == (8, 3)
    assert set(np.round(c[:, 0], 6)) == {-1.0, -0.333333, 0.333333, 1.0}
    assert set(c[:, 1]) == {-0.5, 0.5} and set(c[:, 2]) == {0.0}


def test_basis_is_eq13_on_every_centre_of_the_grid():
    """The kernel walks the grid (heli_control.rbf.grid_table) instead of a list of centres: the same Gaussian
    (13) of every centre of grid_centres, in its order, to the last bit."""
    rng = np.random.default_rng(0)
    for counts, half, walk in (((4, 4, 2, 2), (0.368, 0.281, 0.02, 0.02), _gaussians4),
                               ((3, 1, 2, 5, 2, 2), (0.3, 0.2, 0.5, 0.4, 0.5, 0.6), _gaussians6)):
        c = grid_centres(counts, half)
        points, n = grid_table(counts, half)
        out = np.zeros(len(c))
        for _ in range(10):
            x = rng.uniform(-1, 1, len(counts))
            walk(tuple(x), points, n, 1.0 / 0.49, out)
            d2 = np.zeros(len(c))
            for j in range(len(counts)):  # summed over the dimensions in order, as the kernel does
                d2 += (x[j] - c[:, j]) ** 2
            np.testing.assert_array_equal(out, [math.exp(v) for v in -(1.0 / 0.49) * d2])  # libm's exp, as numba's
        walk(tuple(c[3]), points, n, 1.0 / 0.49, out)
        assert out[3] == 1.0
