"""The Aero 2's geometry (heli_msgs_py.aero2_geometry) and what is drawn from it: the live view's 3D scene
(heli_foxglove.scene, Foxglove's messages) and the report's pose figure (heli_control.pose_figure)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from heli_msgs_py import aero2_geometry as geo

angles = st.floats(min_value=-3.1, max_value=3.1, allow_nan=False)


@given(angles, angles)
def test_the_rotations_give_back_their_angles(theta, psi):
    assert geo.pitch_of(geo.pitch_rotation(theta)) == pytest.approx(theta, abs=1e-12)
    assert geo.yaw_of(geo.yaw_rotation(psi)) == pytest.approx(psi, abs=1e-12)


def test_nose_up_is_pitch_positive_and_counter_clockwise_is_yaw_positive():
    front = (geo.DT, 0.0, 0.0)
    assert geo.to_world("body", front, 0.2, 0.0)[2] > geo.PIVOT_HEIGHT  # nose up
    assert geo.to_world("body", front, -0.2, 0.0)[2] < geo.PIVOT_HEIGHT
    x, y, _z = geo.to_world("body", front, 0.0, 0.3)
    assert y > 0 and x > 0  # seen from above (+z), +x turns toward +y: counter-clockwise
    assert geo.to_world("reference_body", front, 0.2, 0.3) == geo.to_world("body", front, 0.2, 0.3)


def test_positive_volts_give_thrust_that_lifts_the_nose_and_turns_counter_clockwise():
    """Each rotor's thrust for positive volts, as a torque about the pivot (r x F, body frame): the front rotor's
    is about -y (pitch is -theta about y: nose up), the rear rotor's about +z (yaw counter-clockwise) -- the signs
    of the model's Kpp > 0 and Kyy > 0."""
    (front, f_dir), (rear, r_dir) = geo.ROTORS
    t_front, t_rear = np.cross(front, f_dir), np.cross(rear, r_dir)
    assert t_front[1] < 0 and abs(t_front[2]) < 1e-12
    assert t_rear[2] > 0 and t_rear[2] == pytest.approx(geo.DT)
    assert np.isclose(abs(front[0]), geo.DT) and np.isclose(abs(rear[0]), geo.DT)


@given(st.tuples(angles, angles), st.tuples(angles, angles))
def test_rotation_between_takes_one_direction_onto_the_other(a, b):
    def unit(lat, lon):
        return (math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat))

    u, v = unit(*a), unit(*b)
    assert geo.rotate(geo.rotation_between(u, v), u) == pytest.approx(v, abs=1e-9)
    assert geo.rotate(geo.rotation_between(u, tuple(-x for x in u)), u) == pytest.approx(tuple(-x for x in u),
                                                                                         abs=1e-9)


def test_a_bound_marker_turns_red_within_the_warning_margin():
    kc, warn = 0.368, 0.2
    low, high = geo.bound_margins(0.9 * kc, kc)
    assert high == pytest.approx(0.1) and low == pytest.approx(1.9)
    assert geo.bound_colour(high, warn)[0] > 0.9 and geo.bound_colour(low, warn)[1] > 0.7
    assert geo.bound_margins(1.1 * kc, kc)[1] < 0  # beyond it: negative, red
    arc = geo.bound_arc(0, kc)
    assert math.atan2(arc[0][2], arc[0][0]) == pytest.approx(-kc) and math.atan2(arc[-1][2], arc[-1][0]) == \
        pytest.approx(kc)


def test_rotor_colours_say_the_sign_and_the_share_of_the_limit():
    grey = geo.voltage_colour(0.0, 18.0)
    assert grey[0] == grey[1] == grey[2]
    red, blue = geo.voltage_colour(18.0, 18.0), geo.voltage_colour(-18.0, 18.0)
    assert red[0] > 0.8 > red[2] and blue[2] > 0.8 > blue[0]
    assert geo.voltage_colour(40.0, 18.0) == red and geo.voltage_colour(math.nan, 18.0) == grey


# -- the live view's scene (Foxglove's messages) ----------------------------------------------------------
def _decoded(msg):
    """An SDK message (write-only) read back through protobuf, from the schema the SDK advertises for it."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = type(msg).get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data)).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(msg.encode())


def _shown(**kw):
    from heli_foxglove.scene import Shown

    s = Shown()
    s.measured, s.reference, s.volts, s.kc, s.voltage_limit = (7, 0.1, -0.2), (8, 0.12, -0.18), (6.0, -3.0), \
        (0.368, 0.281), 18.0
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def test_the_transforms_are_the_measured_and_the_reference_pose_stamped_with_their_samples():
    from heli_foxglove.scene import transforms

    msg = _decoded(transforms(_shown()))
    pairs = [(t.parent_frame_id, t.child_frame_id) for t in msg.transforms]
    assert pairs == [("world", "yoke"), ("yoke", "body"), ("world", "reference_yoke"),
                     ("reference_yoke", "reference_body")]
    yaw, pitch, ref_yaw, ref_pitch = msg.transforms
    q = lambda t: (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w)  # noqa: E731
    assert geo.yaw_of(q(yaw)) == pytest.approx(-0.2, abs=1e-15) and geo.pitch_of(q(pitch)) == pytest.approx(0.1)
    assert geo.yaw_of(q(ref_yaw)) == pytest.approx(-0.18) and geo.pitch_of(q(ref_pitch)) == pytest.approx(0.12)
    assert (yaw.timestamp.nanos, ref_pitch.timestamp.nanos) == (7, 8)
    assert [t.child_frame_id for t in _decoded(transforms(_shown(reference=None))).transforms] == ["yoke", "body"]


def test_the_scene_has_the_machine_the_ghost_the_bounds_and_thrust_along_the_volts():
    from heli_foxglove.scene import scene

    ents = {e.id: e for e in _decoded(scene(_shown(measured=(7, 0.9 * 0.368, 0.0)), 0.2, 5)).entities}
    assert {"aero2_world", "aero2_yoke", "aero2_body", "aero2_thrust", "aero2_reference", "bounds_pitch",
            "bounds_yaw"} == set(ents)
    top = ents["bounds_pitch"].lines[2]  # the +Kc marker: 10 % of Kc left -> red
    assert top.color.r > 0.9 and ents["bounds_pitch"].lines[1].color.g > 0.7
    assert all(t.color.g > 0.7 for t in ents["bounds_yaw"].lines[1:])
    front, rear = ents["aero2_thrust"].arrows
    head = lambda a: geo.rotate((a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z,  # noqa: E731
                                 a.pose.orientation.w), (1.0, 0.0, 0.0))
    assert head(front) == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)  # +6 V: up
    assert head(rear) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)  # -3 V: the reverse of -y
    bare = {e.id for e in _decoded(scene(_shown(kc=None, reference=None, volts=None), 0.2, 5)).entities}
    assert "bounds_pitch" not in bare and "aero2_reference" not in bare and "aero2_body" in bare


# -- the report's pose figure ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def case2():
    from heli_control.experiment import Scenario, run

    return run("irlc", Scenario(case=2, duration=12.0))


def test_the_pose_figure_draws_the_onset_the_largest_errors_and_the_closest_approach(case2, tmp_path):
    import matplotlib.image

    from heli_control.pose_figure import DPI, FIGSIZE, draw, instants, write_pose_figure

    tr = case2
    picks = instants(tr, [(10.0, "disturbance onset")])
    whys = " | ".join(why for _k, why in picks)
    assert "disturbance onset" in whys and "largest |z1| pitch" in whys and "closest to a bound" in whys
    z1 = np.abs(tr.x[:, :2] - tr.xd)
    assert int(np.argmax(z1[:, 0])) in [k for k, _w in picks] and int(np.argmax(z1[:, 1])) in [k for k, _w in picks]
    assert [k for k, _w in picks] == sorted({k for k, _w in picks})
    path = write_pose_figure(tr, tmp_path / "pose.png", "IRLC", [(10.0, "disturbance onset")])
    assert matplotlib.image.imread(path).shape[:2] == (round(FIGSIZE[1] * DPI), round(FIGSIZE[0] * DPI))
    fig = draw(tr, "IRLC, case 2, paper, limit 24 V", [(10.0, "disturbance onset")])  # the report's title
    fig.canvas.draw()
    box = fig.bbox
    texts = [t for t in [*fig.texts, fig._suptitle, *(x for ax in fig.axes for x in (ax.title, *ax.texts))]
             if t is not None and t.get_text()]
    assert len(texts) >= 9  # the title, and each panel's title and values
    for t in texts:  # nothing clipped: every text inside the figure
        e = t.get_window_extent()
        assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1 and e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1, t.get_text()
