"""Radial basis function networks, eqs. (12)-(13)."""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["RBFBasis", "grid_centres"]


def grid_centres(counts, half_ranges) -> np.ndarray:
    """Centres on a regular grid: dimension ``j`` gets ``counts[j]`` points evenly
    spread over ``[-half_ranges[j], +half_ranges[j]]`` (one point: 0).

    Returns an array of shape ``(prod(counts), len(counts))``.
    """
    if len(counts) != len(half_ranges):
        raise ValueError("counts and half_ranges must have the same length")
    axes = [np.linspace(-h, h, n) if n > 1 else np.zeros(1) for n, h in zip(counts, half_ranges)]
    return np.array(list(itertools.product(*axes)), dtype=float)


class RBFBasis:
    """Gaussian basis ``nu_i(X) = exp(-|X - c_i|^2 / w^2)`` (13), vectorised over centres."""

    def __init__(self, centres: np.ndarray, width: float):
        if width <= 0.0:
            raise ValueError(f"RBF width must be > 0, got {width!r}")
        self.centres = np.ascontiguousarray(centres, dtype=float)
        self.size, self.dim = self.centres.shape
        self._inv_w2 = 1.0 / (width * width)
        # |X - c|^2 = |c|^2 - 2 c'X + |X|^2: one mat-vec per call instead of an (n, m) temporary.
        self._c2 = self._inv_w2 * np.einsum("ij,ij->i", self.centres, self.centres)
        self._c_scaled = 2.0 * self._inv_w2 * self.centres
        self._buf = np.empty(self.size)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Basis vector ``nu(X)`` of shape ``(n,)`` (a new array)."""
        np.dot(self._c_scaled, X, out=self._buf)
        self._buf -= self._c2
        return np.exp(self._buf - self._inv_w2 * float(np.dot(X, X)))
