"""The Aero 2 in 3D: its frames, their axes and signs, its parts and dimensions -- the one home of the geometry
that the live view's 3D scene (``heli_foxglove.scene``) and the report's pose figure (``heli_control.pose_figure``)
both draw.  Pure Python: no ROS, no numpy.

Frames (REP 103: right-handed, x forward, y left, z up; an angle turns by the right-hand rule):

- ``world``: fixed to the table, origin under the pivot, z up, x along the beam at yaw 0 (toward the front rotor,
  motor 0).
- ``yoke``: the part that turns in yaw; origin at the pivot, ``PIVOT_HEIGHT`` above the table.  world -> yoke is
  a rotation of **+psi about z**: yaw positive is counter-clockwise seen from above.
- ``body``: the beam with the two rotors, pitching about the yoke's y axis.  yoke -> body is a rotation of
  **-theta about y**: theta > 0 lifts the front rotor (the +x end), nose up = pitch positive.
- ``reference_yoke``, ``reference_body``: the same two joints at the reference x_d (the ghost).

These are the signs the driver and the controller assume and ``heli rig check`` checks on the rig (docs/aero2.md,
the first-run checklist: nose up, pitch rises; turned counter-clockwise, yaw rises; positive volts on motor 0 lift
the nose, on motor 1 turn the body counter-clockwise), so the drawn machine moves as the real one does.  The front
rotor (motor 0) is horizontal, its thrust vertical (+z of the body for positive volts); the rear rotor (motor 1) is
vertical, its thrust lateral: -y of the body for positive volts, which at x = -DT is a torque of +DT * F about z
(counter-clockwise).

Dimensions: ``DT`` (pivot to rotor centre, 0.168 m) is the user manual's (Table 2); the rotor diameter is that of
the APC 5.0 x 4.6 propellers the manual names (5 in); the rest -- base, post, yoke, beam section, motor sizes, the
pivot's height -- are approximate, to the eye from Quanser's pictures (the manual gives no drawing dimensions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DT", "PIVOT_HEIGHT", "ROTOR_DIAMETER", "FRAMES", "REFERENCE_FRAMES", "Part", "PARTS", "ROTORS",
           "yaw_rotation", "pitch_rotation", "yaw_of", "pitch_of", "rotation_between", "to_world", "rotate",
           "voltage_colour", "bound_margins", "bound_colour", "BOUND_RADIUS", "BOUND_FRAMES", "bound_arc",
           "bound_ticks", "GHOST_COLOUR", "BOUND_WARNING"]

#: Pivot to rotor centre (thrust displacement), m: the user manual's Table 2 (Quanser's model gives 0.16743).
DT = 0.168
#: The propellers' diameter, m: APC 5.0 x 4.6 (5 in), the alternative propellers the manual names; the default
#: 3D-printed 8-vane ones are about as large (approximate).
ROTOR_DIAMETER = 0.127
#: The pivot's height above the table, m (approximate).
PIVOT_HEIGHT = 0.30

#: The moving frames from the table out, each as (frame, its parent).
FRAMES = (("yoke", "world"), ("body", "yoke"))
REFERENCE_FRAMES = (("reference_yoke", "world"), ("reference_body", "reference_yoke"))


@dataclass(frozen=True)
class Part:
    """One solid of the machine: a box or a cylinder in ``frame``, centred at ``centre``; ``size`` is (x, y, z) of
    a box, or (diameter, diameter, length) of a cylinder whose axis points along ``axis`` (a unit vector of the
    frame).  ``rotor``: the motor whose volts colour it (0 front, 1 rear), or None."""

    name: str
    frame: str
    shape: str  # "box" | "cylinder"
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rotor: int | None = None


_BASE_H, _BEAM = 0.05, 0.025
_FRONT_DISC = (DT, 0.0, 0.045)  # above the front motor, the disc horizontal
_REAR_DISC = (-DT, 0.045, 0.0)  # beside the rear motor, the disc vertical (its axis along y)

PARTS = (
    Part("base", "world", "box", (0.0, 0.0, _BASE_H / 2), (0.26, 0.22, _BASE_H)),
    Part("post", "world", "cylinder", (0.0, 0.0, (_BASE_H + PIVOT_HEIGHT - 0.06) / 2),
         (0.04, 0.04, PIVOT_HEIGHT - 0.06 - _BASE_H)),
    Part("yoke", "yoke", "box", (0.0, 0.0, -0.02), (0.05, 0.09, 0.08)),
    Part("beam", "body", "box", (0.0, 0.0, 0.0), (2 * DT, _BEAM, _BEAM)),
    Part("front motor", "body", "cylinder", (DT, 0.0, 0.022), (0.03, 0.03, 0.045)),
    Part("rear motor", "body", "cylinder", (-DT, 0.022, 0.0), (0.03, 0.03, 0.045), axis=(0.0, 1.0, 0.0)),
    Part("front rotor", "body", "cylinder", _FRONT_DISC, (ROTOR_DIAMETER, ROTOR_DIAMETER, 0.006), rotor=0),
    Part("rear rotor", "body", "cylinder", _REAR_DISC, (ROTOR_DIAMETER, ROTOR_DIAMETER, 0.006),
         axis=(0.0, 1.0, 0.0), rotor=1),
)
#: Each rotor's disc centre in the body frame and its thrust direction for positive volts (motor 0, motor 1).
ROTORS = ((_FRONT_DISC, (0.0, 0.0, 1.0)), (_REAR_DISC, (0.0, -1.0, 0.0)))
#: The constraint bounds are drawn on an arc of this radius about the pivot (m): past the front rotor's centre.
BOUND_RADIUS = DT + 0.09

Quaternion = tuple[float, float, float, float]  # (x, y, z, w)


def yaw_rotation(psi: float) -> Quaternion:
    """world -> yoke: +psi about z."""
    return (0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2))


def pitch_rotation(theta: float) -> Quaternion:
    """yoke -> body: -theta about y (nose up for theta > 0)."""
    return (0.0, math.sin(-theta / 2), 0.0, math.cos(-theta / 2))


def yaw_of(q: Quaternion) -> float:
    """psi back from :func:`yaw_rotation`'s quaternion."""
    return 2.0 * math.atan2(q[2], q[3])


def pitch_of(q: Quaternion) -> float:
    """theta back from :func:`pitch_rotation`'s quaternion."""
    return -2.0 * math.atan2(q[1], q[3])


def rotation_between(a, b) -> Quaternion:
    """The shortest rotation taking unit vector ``a`` onto unit vector ``b``."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if dot < -1.0 + 1e-12:  # opposite: half a turn about any axis perpendicular to a
        perp = (0.0, 0.0, 1.0) if abs(a[2]) < 0.9 else (1.0, 0.0, 0.0)
        px, py, pz = a[1] * perp[2] - a[2] * perp[1], a[2] * perp[0] - a[0] * perp[2], a[0] * perp[1] - a[1] * perp[0]
        n = math.sqrt(px * px + py * py + pz * pz)
        return (px / n, py / n, pz / n, 0.0)
    w = 1.0 + dot
    n = math.sqrt(cx * cx + cy * cy + cz * cz + w * w)
    return (cx / n, cy / n, cz / n, w / n)


def rotate(q: Quaternion, v):
    """``v`` turned by ``q``."""
    x, y, z, w = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx)


def to_world(frame: str, point, pitch: float, yaw: float):
    """``point`` of ``frame`` (world, yoke or body; reference_* alike) in the world, the body at (pitch, yaw)."""
    kind = frame.removeprefix("reference_")
    if kind == "world":
        return tuple(point)
    if kind == "body":
        point = rotate(pitch_rotation(pitch), point)
    x, y, z = rotate(yaw_rotation(yaw), point)
    return (x, y, z + PIVOT_HEIGHT)


Colour = tuple[float, float, float, float]  # r, g, b, a in [0, 1]


#: The frame each axis's bounds are drawn in (pitch, yaw): pitch's turns with the yoke, yaw's is the table's.
BOUND_FRAMES = ("yoke", "world")


def _bound_point(axis: int, angle: float, r: float):
    """The point at ``angle`` of ``axis`` on a circle of radius ``r`` about the pivot, in ``BOUND_FRAMES[axis]``."""
    if axis == 0:  # the yoke's x-z plane: where the beam's nose is at pitch = angle
        return (r * math.cos(angle), 0.0, r * math.sin(angle))
    return (r * math.cos(angle), r * math.sin(angle), PIVOT_HEIGHT)  # the horizontal plane of the pivot


def bound_arc(axis: int, kc: float, n: int = 25) -> list:
    """The allowed range [-kc, kc] of ``axis`` (0 pitch, 1 yaw) as ``n`` points of an arc of ``BOUND_RADIUS``."""
    return [_bound_point(axis, -kc + 2.0 * kc * i / (n - 1), BOUND_RADIUS) for i in range(n)]


def bound_ticks(axis: int, kc: float) -> list:
    """The two bound markers of ``axis``, at -kc and at +kc: radial segments across the arc, (inner, outer)."""
    return [(_bound_point(axis, a, 0.8 * BOUND_RADIUS), _bound_point(axis, a, 1.2 * BOUND_RADIUS)) for a in (-kc, kc)]


def voltage_colour(volts: float, limit: float) -> Colour:
    """A rotor's colour: grey at 0 V, toward red for positive volts and toward blue for negative, full at
    ``limit``."""
    f = min(abs(volts) / limit, 1.0) if limit > 0 and math.isfinite(volts) else 0.0
    grey = 0.6
    hot = (0.9, 0.1, 0.1) if volts >= 0 else (0.1, 0.3, 0.95)
    return (grey + f * (hot[0] - grey), grey + f * (hot[1] - grey), grey + f * (hot[2] - grey), 1.0)


def bound_margins(angle: float, kc: float) -> tuple[float, float]:
    """How far ``angle`` is from -kc and from +kc, as fractions of kc (negative: beyond that bound)."""
    return ((angle + kc) / kc, (kc - angle) / kc)


#: The reference's ghost: translucent blue.
GHOST_COLOUR: Colour = (0.3, 0.6, 1.0, 0.3)
#: A bound marker turns red when the body is within this fraction of Kc of it (the live view's ``bound_warning``
#: default and the pose figure's).
BOUND_WARNING = 0.2


def bound_colour(margin: float, warn: float) -> Colour:
    """A bound marker's colour: red when the margin (a fraction of Kc) is below ``warn``, else green."""
    return (0.95, 0.1, 0.1, 1.0) if margin < warn else (0.1, 0.75, 0.2, 1.0)
