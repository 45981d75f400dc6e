"""Test helpers shipped with the bridge: a simulated PX4/ArduPilot autopilot."""
