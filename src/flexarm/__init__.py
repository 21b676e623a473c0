"""flexarm: statics, vibration, nonlinear dynamics and control of robot arms with flexible links."""

__version__ = "0.1.0"
