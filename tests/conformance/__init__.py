"""Differential conformance: the same scripted MAVLink exchanges against the fake autopilot
and against the matching real SITL (fake px4 vs PX4 SITL, fake ardupilot vs ArduCopter
SITL), compared row by row; see docs/conformance.md, which :mod:`.report` writes.
"""
