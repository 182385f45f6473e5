"""The live pipeline, one synchronous tick per batch: calibration, fusion, angles, recogniser,
pointer and action engine wired stage to stage (``pipeline``), with the pointer's gesture
freeze as a pure filter of its own (``freeze``). It sits above the stages it runs and below
the composition root that builds it."""
