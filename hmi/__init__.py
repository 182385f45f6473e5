"""wisp-hmi: control a computer with small body movements through WISP inertial sensors."""

__version__ = "0.1.0"
