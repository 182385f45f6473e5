"""Profiles: the caregiver's settings for one user (docs/profiles.md)."""
