"""The act stage: gestures and motion become key, button and pointer actions (docs/actions.md)."""
