"""The Aero 2 in 3D (heli_foxglove.three_d, heli_foxglove.scene): through a real Foxglove WebSocket client, the 3D
channels carry Foxglove's own schemas (protobuf, decoded here from the descriptor set the server advertises), the
transforms' rotations are the measured and the reference angles, the rate is capped, and a replayed bag streams
the transforms of its recorded measurements."""

from __future__ import annotations

import math
import sys
import time

import pytest
from test_live import Client, _port
from three_d_client import decoder

from conftest import BASE_DOMAIN
from heli_msgs_py import aero2_geometry as geo
from rosutil import Graph, Proc, RosProbe

DOMAIN = BASE_DOMAIN + 2  # this worker's domains are BASE_DOMAIN .. + 2 (conftest)
TF, SCENE = "/heli/3d/transforms", "/heli/3d/scene"
FRAMES = [("world", "yoke"), ("yoke", "body"), ("world", "reference_yoke"), ("reference_yoke", "reference_body")]


def _ns(ts) -> int:
    return ts.seconds * 1_000_000_000 + ts.nanos


def _watch(port: int, seconds: float) -> tuple[list, list, Client]:
    """Subscribe to both 3D channels for ``seconds``: the decoded (log time, FrameTransforms) and SceneUpdates."""
    c = Client(port)
    try:
        c.pump(lambda: TF in c.channels and SCENE in c.channels, timeout=60)
        assert c.channels[TF]["schemaName"] == "foxglove.FrameTransforms", c.channels[TF]
        assert c.channels[SCENE]["schemaName"] == "foxglove.SceneUpdate", c.channels[SCENE]
        tf_cls, scene_cls = decoder(c.channels[TF]), decoder(c.channels[SCENE])
        c.send("subscribe", subscriptions=[{"id": 1, "channelId": c.channels[TF]["id"]},
                                           {"id": 2, "channelId": c.channels[SCENE]["id"]}])
        c.pump(lambda: any(sub == 1 for sub, _t, _p in c.data), timeout=60)
        end = time.monotonic() + seconds
        c.pump(lambda: time.monotonic() > end, timeout=seconds + 30)
    finally:
        c.close()
    tfs = [(ts, tf_cls.FromString(p)) for sub, ts, p in c.data if sub == 1]
    scenes = [scene_cls.FromString(p) for sub, _ts, p in c.data if sub == 2]
    return tfs, scenes, c


def _matched(tfs, seen: dict, frames: tuple[str, str]) -> int:
    """How many transforms to ``frames`` (the yoke and body frames: the measured or the reference pose) show a
    sample ``seen`` holds; each one's yaw and pitch equal that sample's to 1e-9."""
    n = 0
    for _ts, msg in tfs:
        by_child = {t.child_frame_id: t for t in msg.transforms}
        if frames[0] not in by_child:  # that pose is not known yet (the other may be)
            continue
        yaw_tf, pitch_tf = by_child[frames[0]], by_child[frames[1]]
        ns = _ns(yaw_tf.timestamp)
        assert _ns(pitch_tf.timestamp) == ns
        if ns not in seen:
            continue
        pitch, yaw = seen[ns]
        r, q = yaw_tf.rotation, pitch_tf.rotation
        assert geo.yaw_of((r.x, r.y, r.z, r.w)) == pytest.approx(yaw, abs=1e-9)
        assert geo.pitch_of((q.x, q.y, q.z, q.w)) == pytest.approx(pitch, abs=1e-9)
        assert (r.x, r.y, q.x, q.z) == (0.0, 0.0, 0.0, 0.0)  # about z, about y: nothing else
        n += 1
    return n


MEASURED, REFERENCE = ("yoke", "body"), ("reference_yoke", "reference_body")


def test_the_3d_channels_show_the_measured_and_the_reference_pose_at_a_capped_rate():
    from sensor_msgs.msg import JointState

    from heli_msgs_py.interface import RECORD_QOS, TOPICS, read_joint_state

    probe = RosProbe("live3d_probe", domain=DOMAIN)
    seen = {"measured": {}, "reference": {}}

    def keep(kind):
        def on(msg):
            ns, pos, _vel = read_joint_state(msg)
            seen[kind][ns] = pos
        return on

    probe.node.create_subscription(JointState, TOPICS["joint_states"], keep("measured"), RECORD_QOS)
    probe.node.create_subscription(JointState, TOPICS["reference"], keep("reference"), RECORD_QOS)
    g = Graph("--realtime", "--duration", "120", "--live", "0", domain=DOMAIN)
    try:
        port = _port(g)
        g.wait_for("graph up", timeout=60)
        tfs, scenes, _c = _watch(port, 4.0)
    finally:
        g.stop()
        probe.close()
    assert len(tfs) > 40, len(tfs)
    full = [(ts, m) for ts, m in tfs if len(m.transforms) == 4]
    assert full and [(t.parent_frame_id, t.child_frame_id) for t in full[-1][1].transforms] == FRAMES
    assert all(m.transforms[0].translation.z == geo.PIVOT_HEIGHT for _ts, m in tfs)
    # the samples the probe also saw (on a loaded machine a few of the newest may be after its last)
    assert _matched(tfs, seen["measured"], MEASURED) > 0.8 * len(tfs)
    assert _matched(full, seen["reference"], REFERENCE) > 0.8 * len(full)
    # the cap: pose_rate 50 Hz -- in any second of log times at most 52 (a late tick's successor may come sooner,
    # never two within one tick), and never faster than the measurements on average
    times = sorted(ts for ts, _m in tfs)
    busiest = max(sum(1 for t in times[i:] if t - times[i] < 1_000_000_000) for i in range(len(times)))
    print(f"{len(tfs)} transforms in {(times[-1] - times[0]) * 1e-9:.2f} s, the busiest second {busiest}; "
          f"{len(scenes)} scenes")
    assert busiest <= 52
    assert (len(times) - 1) / ((times[-1] - times[0]) * 1e-9) <= 50.5
    _check_scene(scenes, (0.368, 0.281))


def _check_scene(scenes, kc) -> None:
    """The machine, the ghost and the bounds at +-kc are in the scene; the rotors coloured by the volts' sign."""
    assert scenes
    last = {e.id: e for e in scenes[-1].entities}
    assert {"aero2_world", "aero2_yoke", "aero2_body", "aero2_thrust", "aero2_reference", "bounds_pitch",
            "bounds_yaw"} <= set(last), sorted(last)
    assert (last["aero2_body"].frame_id, last["aero2_reference"].frame_id) == ("body", "reference_body")
    assert all(c.color.a < 0.5 for c in last["aero2_reference"].cylinders)  # the ghost is translucent
    for axis, name in enumerate(("pitch", "yaw")):
        arc = last[f"bounds_{name}"].lines[0].points
        ends = [math.atan2(p.z if axis == 0 else p.y, p.x) for p in (arc[0], arc[-1])]
        assert ends == pytest.approx([-kc[axis], kc[axis]], abs=1e-9)
    assert last["bounds_pitch"].frame_id == "yoke" and last["bounds_yaw"].frame_id == "world"


def test_a_replayed_emulated_hardware_bag_streams_the_transforms_of_its_measurements(tmp_path):
    """``heli replay BAG --live``: the transforms are the recorded measurements' (to 1e-9, by stamp), the bounds the
    bag's Kc (passed to the live view: no controller answers in a replay)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from heli_bag.storage import iter_messages
    from heli_msgs_py.interface import TOPICS, read_joint_state
    from heli_nodekit.exit_codes import Exit

    bag = tmp_path / "bag"
    run = Proc([sys.executable, "-m", "heli_bringup", "run", "hardware", "--emulated", "--composed", "--duration", "4",
                "--record", str(bag), "--set", "heli_controller.kc=[0.4,0.3]"], domain=BASE_DOMAIN + 1)
    assert run.proc.wait(120) in (Exit.OK, Exit.TRIPPED_RUN), run.output()[-3000:]
    recorded = {}
    for _topic, _log, _pub, data in iter_messages(bag, [TOPICS["joint_states"]]):
        ns, pos, _vel = read_joint_state(deserialize_message(data, JointState))
        recorded[ns] = pos
    assert len(recorded) > 500, len(recorded)
    replay = Proc([sys.executable, "-m", "heli_bringup", "replay", str(bag), "--loop", "--live", "0"],
                  domain=BASE_DOMAIN + 1)
    try:
        tfs, scenes, c = _watch(_port(replay), 3.0)
    finally:
        replay.stop()
    assert len(tfs) > 30, (len(tfs), c.ops[-5:])
    measured = [(ts, m) for ts, m in tfs if any(t.child_frame_id == "body" for t in m.transforms)]
    assert _matched(measured, recorded, MEASURED) == len(measured)  # every one: the bag holds every measurement
    _check_scene(scenes, (0.4, 0.3))


def test_a_malformed_or_non_finite_input_is_not_drawn_and_is_counted():
    """A typo'd ``ros2 topic pub`` on an input topic: the newest good pose stays drawn, the bad message counted."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from heli_foxglove.three_d import ThreeD
    from heli_msgs_py.interface import QUANTIZED, TOPICS, fill_joint_state, make_joint_state

    three_d = ThreeD(50.0, 5.0, 0.2)
    good = serialize_message(fill_joint_state(make_joint_state(), 2_000_000, (0.1, -0.2), (0.0, 0.0)))
    nan = serialize_message(fill_joint_state(make_joint_state(), 4_000_000, (math.nan, 0.0), (0.0, 0.0)))
    three_d.offer(TOPICS["joint_states"], good)
    three_d._decode()
    assert three_d.shown.measured == (2_000_000, 0.1, -0.2) and three_d.rejected == 0
    three_d.offer(TOPICS["joint_states"], nan)
    three_d.offer(TOPICS["reference"], b"\x00\x01\x00\x00garbage")
    three_d.offer(TOPICS["voltage_quantized"], serialize_message(Float64MultiArray(data=[1.0])))  # wrong length
    three_d._decode()
    assert three_d.shown.measured == (2_000_000, 0.1, -0.2) and three_d.shown.reference is None
    assert three_d.rejected == 3 and three_d.shown.volts is None
    three_d.offer(TOPICS["voltage_quantized"], serialize_message(QUANTIZED.fill(QUANTIZED.make(), (3.0, -2.0), 0)))
    three_d.offer("/heli/controller/state", good)  # not an input: ignored
    three_d._decode()
    assert three_d.shown.volts == (3.0, -2.0) and three_d.rejected == 3


def test_no_transforms_go_out_before_a_pose_is_known():
    """Volts alone (the quantizer's answer came first) send no transforms: an empty FrameTransforms reached a client
    once; the first pose does."""
    from rclpy.serialization import serialize_message

    from heli_foxglove.three_d import ThreeD
    from heli_msgs_py.interface import QUANTIZED, TOPICS, fill_joint_state, make_joint_state

    class Sink:  # stands for a subscribed client: what the channel's log was given
        def __init__(self):
            self.logged = []

        def has_sinks(self):
            return True

        def log(self, msg, log_time=None):
            self.logged.append(msg)

    three_d = ThreeD(50.0, 5.0, 0.2)
    three_d.transforms_channel, three_d.scene_channel = Sink(), Sink()
    three_d.offer(TOPICS["voltage_quantized"], serialize_message(QUANTIZED.fill(QUANTIZED.make(), (3.0, -2.0), 0)))
    three_d.publish(1.0, 0, lambda: (None, None))
    assert three_d.transforms_channel.logged == [] and three_d.sent == 0 and three_d.scenes == 1
    three_d.offer(TOPICS["joint_states"],
                  serialize_message(fill_joint_state(make_joint_state(), 2_000_000, (0.1, -0.2), (0.0, 0.0))))
    three_d.publish(2.0, 0, lambda: (None, None))
    assert len(three_d.transforms_channel.logged) == 1 and three_d.sent == 1
    three_d.publish(3.0, 0, lambda: (None, None))  # nothing new: nothing sent
    assert three_d.sent == 1
