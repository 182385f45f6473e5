"""Fusion: calibrated samples to orientation (VQF, North-West-Up), body-segment frames,
anatomical angles and rates, joint angles, and range of motion."""
