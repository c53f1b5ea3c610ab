"""Facts of the Aero 2's HIL card that the driver's board and the emulated card share (channels,
counts, clock and enumeration values; Quanser Aero 2 user manual and HIL API documentation)."""

import numpy as np

from heli_sim.sensor import ENCODER_COUNTS as _PITCH_YAW

BOARD_TYPE = "quanser_aero2_usb"
#: Counts per revolution (quadrature 4X) of encoder channels 0-3: motor 0, motor 1, pitch, yaw (UM p.7;
#: pitch and yaw from the sensor model, their one home).
ENCODER_COUNTS = {0: 2048, 1: 2048, 2: _PITCH_YAW[0], 3: _PITCH_YAW[1]}
ENCODERS = np.array([2, 3], dtype=np.uint32)  # pitch, yaw
TACHOMETER_BASE = 14000  # other channel 14000 + n: speed of encoder n, counts/s
ALL_ENCODERS = np.array([0, 1, 2, 3], dtype=np.uint32)
TACHOMETERS = TACHOMETER_BASE + ENCODERS  # pitch, yaw encoder speed, counts/s (uint32)
CURRENTS = np.array([0, 1], dtype=np.uint32)  # motor 0 / 1 current, A
MOTORS = np.array([0, 1], dtype=np.uint32)  # analog out: front (pitch) rotor, rear (yaw) rotor
AMPLIFIERS = np.array([0, 1], dtype=np.uint32)  # digital out: amplifier enables
LEDS = np.array([11000, 11001, 11002], dtype=np.uint32)
HARDWARE_CLOCK_0 = 0  # quanser.hardware.Clock.HARDWARE_CLOCK_0
OVERWRITE_ON_OVERFLOW = 1  # quanser.hardware.enumerations.BufferOverflowMode
INFINITE = 0x7FFFFFFF  # HIL.INFINITE
DIGITAL_LOW = 0  # quanser.hardware.DigitalState.LOW

# -- error codes (Quanser's error_codes.py lists them positive; the C calls return them negated) --------------
QERR_OUT_OF_MEMORY = 1
QERR_BOARD_NOT_FOUND = 108
QERR_BUFFER_OVERFLOW = 111
QERR_HIL_WRITE_NOT_SUPPORTED = 504
#: 595-599: a watchdog function this card does not support; 596 is the stop, 599 the clear.
QERR_WATCHDOG_NOT_SUPPORTED = range(595, 600)
QERR_HIL_WATCHDOG_STOP = 596
QERR_HIL_WATCHDOG_CLEAR = 599
QERR_DIGITAL_EXPIRATION_STATE_TRISTATE_INVALID = 797
QERR_BOARD_ALREADY_OPEN = 1073


def hil_error_code(error) -> int | None:
    """The positive Quanser code of a HILError (its ``error_code`` is the C call's negative return), or None."""
    code = getattr(error, "error_code", None)
    return abs(int(code)) if isinstance(code, int) else None
