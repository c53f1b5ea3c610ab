"""Centres of the radial basis function networks (12)-(13); the Gaussians (13) are evaluated in
irlc_kernel.py."""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["grid_centres"]


def grid_centres(counts, half_ranges) -> np.ndarray:
    """Centres on a regular grid: dimension ``j`` gets ``counts[j]`` points evenly
    spread over ``[-half_ranges[j], +half_ranges[j]]`` (one point: 0).

    Returns an array of shape ``(prod(counts), len(counts))``.
    """
    if len(counts) != len(half_ranges):
        raise ValueError("counts and half_ranges must have the same length")
    axes = [np.linspace(-h, h, n) if n > 1 else np.zeros(1) for n, h in zip(counts, half_ranges)]
    return np.array(list(itertools.product(*axes)), dtype=float)
