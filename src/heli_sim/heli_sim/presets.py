"""Plant presets as files: the one home of every machine's numbers (issue 28).

A preset is a YAML file (``config/presets/paper.yaml`` shows the form): ``name``, ``source`` (where the numbers
come from), ``parameters`` -- every field of heli_sim.model.PlantParams as ``{value, unit}`` in the units of
:data:`UNITS` -- and ``defaults``, the scenario values that go with the machine (the disturbance amplitude of
(49) a batch run uses, the reference's ramp-in, the sensor a batch run measures with).  ``paper`` and ``aero2``
ship in ``config/presets/``; anything else is a path (``--preset my_rig.yaml``).  A file is checked whole when it
is read: one line names what is wrong (a missing or unknown field, a unit, a non-physical value).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

from heli_nodekit.share import share_candidates

from .model import CASE_UNCERTAINTY, Disturbance, PlantParams, TruePlant
from .sensor import SENSORS, SensorModel

__all__ = ["UNITS", "SHIPPED", "Preset", "PresetError", "load", "plant_params", "why_not", "preset_dir", "make_plant",
           "sensor_model"]

#: The unit of each PlantParams field in a preset file.
UNITS = {"jp": "kg m^2", "jy": "kg m^2", "m": "kg", "l_cm": "m", "g": "m/s^2", "dp": "N m s/rad",
         "dy": "N m s/rad", "ksp": "N m/rad", "kpp": "N m/V", "kpy": "N m/V", "kyp": "N m/V", "kyy": "N m/V"}
#: Fields that must be > 0 (inertias, mass) and >= 0 (lengths, gravity, damping, stiffness); torques any sign.
POSITIVE = ("jp", "jy", "m")
NON_NEGATIVE = ("l_cm", "g", "dp", "dy", "ksp")
#: The presets shipped in config/presets/ (a name is one of these; anything else is a file's path).
SHIPPED = ("paper", "aero2")
DEFAULTS = ("disturbance_amplitude", "reference_ramp", "sensor")


class PresetError(ValueError):
    """A preset that cannot be used: the message is one line naming the file and what is wrong."""


@dataclass(frozen=True)
class Preset:
    name: str
    source: str
    path: str
    params: PlantParams
    disturbance_amplitude: float  # rad/s^2, (49)'s amplitude by default
    reference_ramp: float  # s, the reference's ramp-in by default
    sensor: str  # a key of heli_sim.sensor.SENSORS: what a batch run measures by default


def preset_dir() -> Path:
    """config/presets/: ``$HELI_CONFIG_DIR/presets`` if it exists, else the checkout's or the installed copy."""
    env = os.environ.get("HELI_CONFIG_DIR")
    tried = [Path(env) / "presets"] if env else []
    tried += list(share_candidates("heli_sim", __file__, "config/presets", "presets"))
    for d in tried:
        if (d / "paper.yaml").is_file():
            return d
    raise PresetError("no preset directory found (looked in: " + ", ".join(map(str, tried)) + ")")


def _path(name_or_path: str) -> Path:
    if name_or_path in SHIPPED:
        return preset_dir() / f"{name_or_path}.yaml"
    p = Path(name_or_path).expanduser()
    if not p.is_file():
        raise PresetError(f"{name_or_path!r} is neither a shipped preset ({', '.join(SHIPPED)}) nor a file")
    return p


@functools.lru_cache(maxsize=64)
def load(name_or_path: str) -> Preset:
    """The preset ``name_or_path`` (a name of :data:`SHIPPED` or a file), checked; PresetError otherwise.  Read
    once per process (a node looks its preset up on every braking step)."""
    return _parse(_path(str(name_or_path)))


def plant_params(name_or_path: str) -> PlantParams:
    return load(name_or_path).params


def why_not(name_or_path) -> str:
    """"" if ``name_or_path`` is a usable preset, else why not (a ParamSpec's ``validate``)."""
    try:
        load(name_or_path)
    except (PresetError, OSError) as e:
        return str(e)
    return ""


def _number(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise PresetError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _parse(path: Path) -> Preset:
    import yaml

    where = f"preset {path}"
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise PresetError(f"{where}: not YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise PresetError(f"{where}: needs name, source, parameters and defaults")
    unknown = sorted(set(doc) - {"name", "source", "parameters", "defaults"})
    missing = [k for k in ("name", "source", "parameters", "defaults") if k not in doc]
    if unknown or missing:
        raise PresetError(f"{where}: " + "; ".join(([f"missing {', '.join(missing)}"] if missing else [])
                                                   + ([f"unknown {', '.join(unknown)}"] if unknown else [])))
    params = doc["parameters"] if isinstance(doc["parameters"], dict) else {}
    values = {}
    for name, unit in UNITS.items():
        entry = params.get(name)
        if not isinstance(entry, dict) or set(entry) != {"value", "unit"}:
            raise PresetError(f"{where}: parameters.{name} needs {{value, unit: {unit}}}, got {entry!r}")
        if entry["unit"] != unit:
            raise PresetError(f"{where}: parameters.{name} is in {unit}, got unit {entry['unit']!r}")
        v = values[name] = _number(f"{where}: parameters.{name}", entry["value"])
        if (name in POSITIVE and v <= 0.0) or (name in NON_NEGATIVE and v < 0.0):
            raise PresetError(f"{where}: parameters.{name} = {v:g} {unit} is not physical (must be "
                              f"{'> 0' if name in POSITIVE else '>= 0'})")
    extra = sorted(set(params) - set(UNITS))
    if extra:
        raise PresetError(f"{where}: unknown parameters {', '.join(extra)} (a preset has {', '.join(UNITS)})")
    if values["kpp"] * values["kyy"] - values["kpy"] * values["kyp"] == 0.0:
        raise PresetError(f"{where}: the torque constants' matrix [[kpp, kpy], [kyp, kyy]] is singular: the two "
                          "rotors cannot steer the two axes")
    return Preset(str(doc["name"]), str(doc["source"]), str(path), _plant(doc["name"], values),
                  *_defaults(where, doc["defaults"]))


def _plant(name, values: dict) -> PlantParams:
    names = [f.name for f in fields(PlantParams) if f.name != "name"]
    assert sorted(names) == sorted(UNITS), "UNITS must name every PlantParams field"
    return PlantParams(name=str(name), **{k: values[k] for k in names})


def _defaults(where: str, d) -> tuple[float, float, str]:
    if not isinstance(d, dict) or sorted(d) != sorted(DEFAULTS):
        raise PresetError(f"{where}: defaults needs exactly {', '.join(DEFAULTS)}, got {d!r}")
    amplitude = _number(f"{where}: defaults.disturbance_amplitude", d["disturbance_amplitude"])
    ramp = _number(f"{where}: defaults.reference_ramp", d["reference_ramp"])
    if amplitude < 0.0 or ramp < 0.0:
        raise PresetError(f"{where}: defaults.disturbance_amplitude and reference_ramp must be >= 0")
    if d["sensor"] not in SENSORS:
        raise PresetError(f"{where}: defaults.sensor must be one of {', '.join(SENSORS)}, got {d['sensor']!r}")
    return amplitude, ramp, d["sensor"]


def make_plant(preset: str = "paper", case: int = 2, disturbance_amplitude: float | None = None,
               disturbance_onset: float = 10.0, uncertainty: float | None = None,
               disturbance_end: float = math.inf) -> TruePlant:
    """The Section IV plant for ``case`` (1 or 2) on a preset (heli_sim.presets: ``paper``, ``aero2`` or a file);
    ``uncertainty`` (c in ``dL = c L``) replaces the case's when given (a sweep's).

    ``disturbance_amplitude`` defaults to the preset's: the paper's 2 rad/s^2 on the paper preset, 0.2 on the
    aero2 preset, whose real torque constants cannot reject 2 rad/s^2 within 24 V (docs/algorithm.md).
    """
    if case not in CASE_UNCERTAINTY:
        raise ValueError(f"case must be one of {sorted(CASE_UNCERTAINTY)}, got {case!r}")
    p = load(preset)
    if disturbance_amplitude is None:
        disturbance_amplitude = p.disturbance_amplitude
    return TruePlant(
        params=p.params,
        uncertainty=CASE_UNCERTAINTY[case] if uncertainty is None else uncertainty,
        disturbance=Disturbance(amplitude=disturbance_amplitude, onset=disturbance_onset, end=disturbance_end),
    )


def sensor_model(name: str | None, preset: str) -> SensorModel:
    """The sensor ``name`` (a key of :data:`SENSORS`); ``None`` or "": the preset's (heli_sim.presets) -- the
    exact state on the paper preset (the paper's assumption), the rig's encoders and tachometer on the aero2
    preset."""
    if not name:
        name = load(preset).sensor
    if name not in SENSORS:
        raise ValueError(f"sensor must be one of {sorted(SENSORS)}, got {name!r}")
    return SENSORS[name]
