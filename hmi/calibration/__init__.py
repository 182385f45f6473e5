"""Calibration: raw counts to SI units (paper: "Calibration theory"), then better than the paper."""

GIMBAL_MOUNTING_NAMES = ("z-up", "x-up", "y-up")
"""The motorised gimbal's documented mountings (their rotations: hmi.calibration.magnetometer), named
here so the command line can offer them without importing SciPy's optimiser (0.6 s of every
``hmi`` command's start)."""
