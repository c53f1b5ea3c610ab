"""IRLC control of a 2-DOF helicopter: quantizer, RBF networks, controllers (no ROS here)."""
