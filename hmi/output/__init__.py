"""Output backends: one per platform behind one small interface (hmi.output.backend)."""
