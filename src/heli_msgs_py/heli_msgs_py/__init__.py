"""The graph's interface: topic names, QoS, joint names and array layouts (one home for each)."""

#: Joint names of /heli/joint_states, in state order.
JOINT_NAMES = ("pitch", "yaw")
