"""The servo command path: MULTI codec, calibration, driver core, serial link. Pure."""
