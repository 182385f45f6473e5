"""The composition root: the one place that builds sources, stages and sinks for every job
and wires them together. Everything below it (the stages, ``output``, ``profiles``) gets
what it needs passed in; the command line above it only parses, calls one function here
with typed arguments, and prints.

- ``sources``: URLs to sources, with ``sim:`` (the simulator) registered here;
- ``streaming``: the stream loop every job that reads a source runs; record, replay, export;
- ``live_session``: the live pipeline (``hmi run``) as a session object;
- ``demo``: the same on the embedded default (``hmi demo``);
- ``guided``: the guided sessions (live magnetometer calibration, ROM, gesture recording);
- ``simulated``: the simulated base station for ``hmi monitor``, ``hmi simulate`` and the demo;
- ``data_home``: where each user's data lives.
"""
