"""IRLC control of a 2-DOF helicopter: quantizer, RBF networks, controllers (no ROS here)."""

#: The controllers by name (heli_control.controllers makes them).  Here, in the package's light top, so a
#: command's argument parser can offer them without importing the compiled IRLC step (~1 s).
CONTROLLERS = ("irlc", "annc", "rlc", "pd")
