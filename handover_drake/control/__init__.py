"""Pure control laws (no Drake contexts): joint PD with gravity compensation."""
