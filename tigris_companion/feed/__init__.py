"""The observation feed's format, below both its sender (the SITL's camera) and its receiver (the service): wire.py."""
