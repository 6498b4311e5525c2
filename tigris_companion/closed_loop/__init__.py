"""Closed-loop flights on one simulated clock: the SITL and the service in lock-step (lockstep.py)."""
