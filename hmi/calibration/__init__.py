"""Calibration: raw counts to SI units (paper: "Calibration theory"), then better than the paper."""
