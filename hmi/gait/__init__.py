"""Gait analysis from one foot or shank sensor: strides and gait events (docs/gait.md)."""
