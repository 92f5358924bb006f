"""Simulated transfer system (actuator, friction, load cell, encoder) and physical specimen."""
