"""Simulated users who follow the guided sessions' prompts: a range-of-motion session and a
gesture recording session, each on one simulated WISP, as in-process sources."""

from __future__ import annotations

import numpy as np

from hmi.simulator.source import SimulatedSource
from hmi.simulator.system import SimulationSettings, WispSystem


def simulated_rom_source(*, seed: int, sensor: int, site, phases, reach_deg, realtime: bool):
    """A simulated user who follows the ROM session's prompts, the WISP strapped on at a
    random angle (so the guided alignment has something to find)."""
    from scipy.spatial.transform import Rotation

    from hmi.simulator.motion import ScriptedSegment

    rng = np.random.default_rng([seed, sensor, 77])
    mounting = Rotation.from_rotvec(rng.normal(0, 0.5, 3)).as_matrix()
    script = [(p.duration_s, p.axis if p.axis is not None else (1 if p.name == "align" else None),
               reach_deg[p.axis] if p.axis is not None else 20.0,
               3 if p.axis is not None else 0.5) for p in phases]
    motion = ScriptedSegment(Rotation.from_euler("Z", rng.uniform(0, 360), degrees=True),
                             mounting, script)
    system = WispSystem(SimulationSettings(n_wisps=1, seed=seed, first_sensor_id=sensor),
                        motions={sensor: motion})
    total = sum(p.duration_s for p in phases)
    return SimulatedSource(system, seconds=total, realtime=realtime), motion


def simulated_recording_source(*, seed: int, sensor: int, slots, realtime: bool, session: int = 0):
    """A simulated user who follows the recording session's prompts (a short reaction
    time after each 'now'), rests, then goes about ordinary activity. ``session``: another
    session of the same user (other performances; 0 is the first)."""
    from hmi.simulator.gestures import GestureSession, SimulatedUser, perform
    from hmi.simulator.motion import Delayed, activity_session

    rng = np.random.default_rng([seed, sensor, 88] + ([session] if session else []))
    user = SimulatedUser.draw(np.random.default_rng([seed, 42]))
    performances = [perform(s.label, s.start_s + rng.uniform(0.3, 0.6), user, rng)
                    for s in slots if s.kind == "take"]
    activity = next((s for s in slots if s.kind == "activity"), None)  # none when a take is redone
    background = None if activity is None else \
        Delayed(activity_session(rng, activity.duration_s, reach_deg=(25.0, 12.0, 8.0)), activity.start_s)
    motion = GestureSession(performances, user, rng, background=background)
    system = WispSystem(SimulationSettings(n_wisps=1, seed=seed, first_sensor_id=sensor),
                        motions={sensor: motion})
    total = slots[-1].start_s + slots[-1].duration_s + 1.0
    return SimulatedSource(system, seconds=total, realtime=realtime)
