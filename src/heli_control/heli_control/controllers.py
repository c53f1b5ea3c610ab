"""The controllers behind one interface: ``reset()`` and ``update(t, dt, y, ref) -> u``."""

from __future__ import annotations

from dataclasses import fields

from heli_sim.model import PlantParams

from . import CONTROLLERS

from .irlc import ANNC_OVERRIDES, INTERNAL_LABELS, RLC_OVERRIDES, ControllerConfigError, IRLCController, IRLCParams
from .pd import LABELS as PD_LABELS
from .pd import PDController, PDParams

__all__ = ["CONTROLLERS", "BASELINE_OVERRIDES", "make_controller", "make_params", "controller_from_params",
           "internal_labels"]

#: The IRLCParams switches that define each baseline (docs/algorithm.md, "Baselines").
BASELINE_OVERRIDES = {"annc": ANNC_OVERRIDES, "rlc": RLC_OVERRIDES}


def make_params(name: str, **overrides):
    """The parameter snapshot of controller ``name`` with ``overrides`` applied."""
    if name == "pd":
        cls, base = PDParams, {}
    elif name in ("irlc", "annc", "rlc"):
        cls = IRLCParams
        base = BASELINE_OVERRIDES.get(name, {})
    else:
        raise ControllerConfigError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ControllerConfigError(f"unknown parameter(s) for {name}: {', '.join(unknown)}")
    return cls(**{**base, **overrides}).validate()


def make_controller(name: str, plant: PlantParams, **overrides):
    """A fresh controller ``name`` (irlc | annc | rlc | pd) on the nominal ``plant``."""
    return controller_from_params(name, make_params(name, **overrides), plant)


def controller_from_params(name: str, params, plant: PlantParams):
    """A fresh controller ``name`` from a validated parameter snapshot."""
    if name == "pd":
        return PDController(params, plant)
    return IRLCController(params, plant, name=name)


def internal_labels(name: str) -> tuple[str, ...]:
    return PD_LABELS if name == "pd" else INTERNAL_LABELS
