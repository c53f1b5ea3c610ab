"""Quanser Aero 2 driver: board interface (real HIL and emulated), safety functions, driver node."""
