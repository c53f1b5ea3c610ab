"""Centres of the radial basis function networks (12)-(13); the Gaussians (13) are evaluated in
irlc_kernel.py."""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["grid_axes", "grid_centres", "grid_table"]


def grid_axes(counts, half_ranges) -> list[np.ndarray]:
    """The grid's points per dimension: dimension ``j`` gets ``counts[j]`` points evenly spread over
    ``[-half_ranges[j], +half_ranges[j]]`` (one point: 0)."""
    if len(counts) != len(half_ranges):
        raise ValueError("counts and half_ranges must have the same length")
    return [np.linspace(-h, h, n) if n > 1 else np.zeros(1) for n, h in zip(counts, half_ranges)]


def grid_centres(counts, half_ranges) -> np.ndarray:
    """Centres on the regular grid of :func:`grid_axes`, the last dimension fastest (``itertools.product``).

    Returns an array of shape ``(prod(counts), len(counts))``.
    """
    return np.array(list(itertools.product(*grid_axes(counts, half_ranges))), dtype=float)


def grid_table(counts, half_ranges) -> tuple[np.ndarray, np.ndarray]:
    """The grid as irlc_kernel evaluates it: ``(points, counts)``, ``points[j, :counts[j]]`` dimension ``j``'s
    (padded with NaN), so that centre ``i`` of :func:`grid_centres` is ``points[j, i_j]`` per dimension."""
    axes = grid_axes(counts, half_ranges)
    points = np.full((len(axes), max(len(a) for a in axes)), np.nan)
    for j, a in enumerate(axes):
        points[j, :len(a)] = a
    return points, np.array([len(a) for a in axes], dtype=np.int64)
