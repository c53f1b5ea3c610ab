"""Plant model of the 2-DOF helicopter (no ROS in model.py)."""
