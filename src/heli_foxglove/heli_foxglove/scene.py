"""The Aero 2 in Foxglove's 3D panel: the geometry of ``heli_msgs_py.aero2_geometry`` as Foxglove's own schemas
(``foxglove.messages``: FrameTransforms, SceneUpdate), with no ROS in it.

- **Transforms** (:func:`transforms`): world -> yoke (+psi about z, the pivot's height up) and yoke -> body (-theta
  about y) at the measurement, the same two for ``reference_yoke`` / ``reference_body`` at x_d; each stamped with
  the sample it shows (the measurement's or the reference's header stamp).
- **Scene** (:func:`scene`): the machine from its parts (base, post, yoke, beam, motors, rotor discs), the rotors
  coloured by the applied volts (grey at 0, red positive, blue negative, full at the voltage limit) with an arrow
  along each rotor's thrust (its length the volts' share of the limit), the reference as a translucent ghost of the
  body, and the constraint bounds +-Kc as an arc per axis with a marker at each end, red when the body is within
  ``warn`` x Kc of it (green otherwise).  The entities of the moving frames are frame-locked: they move with the
  transforms, so the scene itself need not be sent at the measurements' rate.
"""

from __future__ import annotations

import foxglove.messages as fm

from heli_msgs_py import aero2_geometry as geo

__all__ = ["transforms", "scene", "stamp", "Shown", "TRANSFORMS_TOPIC", "SCENE_TOPIC"]

#: The live view's 3D channels (Foxglove channels only: not ROS topics, not recorded -- a bag's 3D is its replay's).
TRANSFORMS_TOPIC = "/heli/3d/transforms"
SCENE_TOPIC = "/heli/3d/scene"

_ARC = (0.55, 0.55, 0.55, 0.8)


class Shown:
    """What the scene shows: the newest measurement and reference ``(stamp ns, pitch, yaw)``, the applied volts
    ``(V_p, V_y)``, the bounds Kc and the voltage limit (None: not known yet)."""

    def __init__(self):
        self.measured: tuple[int, float, float] | None = None
        self.reference: tuple[int, float, float] | None = None
        self.volts: tuple[float, float] | None = None
        self.kc: tuple[float, float] | None = None
        self.voltage_limit: float | None = None


def stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _q(q) -> fm.Quaternion:
    return fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])


def _v(p) -> fm.Vector3:
    return fm.Vector3(x=p[0], y=p[1], z=p[2])


def _colour(c) -> fm.Color:
    return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])


def _pair(frames, ns: int, pitch: float, yaw: float) -> list[fm.FrameTransform]:
    (yoke, world), (body, _) = frames
    return [fm.FrameTransform(timestamp=stamp(ns), parent_frame_id=world, child_frame_id=yoke,
                              translation=fm.Vector3(x=0.0, y=0.0, z=geo.PIVOT_HEIGHT),
                              rotation=_q(geo.yaw_rotation(yaw))),
            fm.FrameTransform(timestamp=stamp(ns), parent_frame_id=yoke, child_frame_id=body,
                              translation=fm.Vector3(x=0.0, y=0.0, z=0.0), rotation=_q(geo.pitch_rotation(pitch)))]


def transforms(shown: Shown) -> fm.FrameTransforms:
    """The measured pose's two transforms, then the reference's (each pair only once it is known)."""
    out = []
    if shown.measured is not None:
        out += _pair(geo.FRAMES, *shown.measured)
    if shown.reference is not None:
        out += _pair(geo.REFERENCE_FRAMES, *shown.reference)
    return fm.FrameTransforms(transforms=out)


def _pose(centre, axis=(0.0, 0.0, 1.0), along=(0.0, 0.0, 1.0)) -> fm.Pose:
    """A primitive's pose: at ``centre``, its own ``along`` axis turned onto ``axis``."""
    return fm.Pose(position=_v(centre),
                   orientation=_q(geo.rotation_between(along, axis)))


def _solid(part: geo.Part, colour) -> dict:
    """``part`` as a cube or cylinder primitive: {"cubes": [...]} or {"cylinders": [...]}."""
    size = _v(part.size)
    if part.shape == "box":
        return {"cubes": [fm.CubePrimitive(pose=_pose(part.centre), size=size, color=_colour(colour))]}
    return {"cylinders": [fm.CylinderPrimitive(pose=_pose(part.centre, part.axis), size=size, bottom_scale=1.0,
                                               top_scale=1.0, color=_colour(colour))]}


def _merged(*groups: dict) -> dict:
    out: dict = {}
    for g in groups:
        for k, v in g.items():
            out.setdefault(k, []).extend(v)
    return out


_GREY = {"base": (0.25, 0.25, 0.28, 1.0), "post": (0.4, 0.4, 0.42, 1.0), "yoke": (0.35, 0.35, 0.38, 1.0),
         "beam": (0.15, 0.15, 0.17, 1.0), "front motor": (0.3, 0.3, 0.3, 1.0), "rear motor": (0.3, 0.3, 0.3, 1.0)}


def _thrust_arrows(volts, limit) -> list[fm.ArrowPrimitive]:
    out = []
    for (centre, direction), v in zip(geo.ROTORS, volts):
        share = min(abs(v) / limit, 1.0) if limit > 0 else 0.0
        if share < 1e-3:
            continue
        sign = 1.0 if v > 0 else -1.0
        out.append(fm.ArrowPrimitive(pose=_pose(centre, tuple(sign * d for d in direction), (1.0, 0.0, 0.0)),
                                     shaft_length=0.02 + 0.12 * share, shaft_diameter=0.008, head_length=0.025,
                                     head_diameter=0.02, color=_colour(geo.voltage_colour(v, limit))))
    return out


def _entity(eid: str, frame: str, ns: int, **primitives) -> fm.SceneEntity:
    return fm.SceneEntity(timestamp=stamp(ns), frame_id=frame, id=eid, frame_locked=True, **primitives)


def _bounds(shown: Shown, warn: float, ns: int) -> list[fm.SceneEntity]:
    out = []
    for axis, name in enumerate(("pitch", "yaw")):
        kc = shown.kc[axis]
        angle = shown.measured[1 + axis] if shown.measured is not None else 0.0
        arc = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=3.0, scale_invariant=True,
                               points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in geo.bound_arc(axis, kc)],
                               color=_colour(_ARC))
        ticks = [fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineList, thickness=6.0, scale_invariant=True,
                                  points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in seg],
                                  color=_colour(geo.bound_colour(margin, warn)))
                 for seg, margin in zip(geo.bound_ticks(axis, kc), geo.bound_margins(angle, kc))]
        out.append(_entity(f"bounds_{name}", geo.BOUND_FRAMES[axis], ns, lines=[arc, *ticks]))
    return out


def scene(shown: Shown, warn: float, ns: int) -> fm.SceneUpdate:
    """Every entity of the scene (each replaces the one of the same id a client has): the machine at the
    measured frames, the ghost at the reference's, the bounds when Kc is known."""
    volts = shown.volts or (0.0, 0.0)
    limit = shown.voltage_limit or max(map(abs, volts)) or 1.0  # not known: the volts shown are the full colour
    frames: dict[str, list[dict]] = {}
    ghost: list[dict] = []
    for part in geo.PARTS:
        colour = (geo.voltage_colour(volts[part.rotor], limit) if part.rotor is not None
                  else _GREY[part.name])
        frames.setdefault(part.frame, []).append(_solid(part, colour))
        if part.frame == "body":
            ghost.append(_solid(part, geo.GHOST_COLOUR))
    entities = [_entity(f"aero2_{frame}", frame, ns, **_merged(*groups)) for frame, groups in frames.items()]
    entities.append(_entity("aero2_thrust", "body", ns, arrows=_thrust_arrows(volts, limit)))
    if shown.reference is not None:
        entities.append(_entity("aero2_reference", "reference_body", ns, **_merged(*ghost)))
    if shown.kc is not None:
        entities += _bounds(shown, warn, ns)
    return fm.SceneUpdate(entities=entities)
