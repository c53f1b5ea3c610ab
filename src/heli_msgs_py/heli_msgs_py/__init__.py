"""The graph's message contract: topic names, types, QoS, joint names, array layouts, stamps, schema text."""

#: Joint names of /heli/joint_states, in state order.
JOINT_NAMES = ("pitch", "yaw")
