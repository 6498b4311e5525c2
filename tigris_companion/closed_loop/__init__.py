"""Closed-loop search: lock-step flights (the SITL and the service on one simulated clock) and their Monte Carlo."""
