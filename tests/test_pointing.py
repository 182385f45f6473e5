"""The pointing task: a user with 30 % of the normal head range of motion reaches all four
corners of a 1920x1080 screen and clicks (dwell) 32-px targets anywhere on it, in
joystick mode (tilt and nod: the mode made for a small range, and drift-free).

Closed loop through the real chain: the simulated WISP's bytes -> decoder -> calibration
-> fusion -> angles -> pointer -> dry-run screen; the simulated user sees the pointer
(with a reaction delay) and moves their head.
"""

from __future__ import annotations

import io
import json

import numpy as np

from hmi.app import live_session
from hmi.feedback.events import EventStream
from hmi.io.decoder import StreamDecoder
from hmi.output.dry_run import DryRunOutput
from hmi.profiles import schema
from hmi.simulator.head_user import PointingUser
from hmi.simulator.system import SimulationSettings, WispSystem

NORMAL_REACH_DEG = (70.0, 50.0, 45.0)  # turn, nod, tilt, either way, unimpaired adult
PROFILE = """
schema = 1
name = "Head pointer with dwell clicks"
[[sensors]]
id = 1
site = "head"
calibration = "calibrations/wisp-1.json"
[pointer]
mode = "joystick"            # velocity from the angle: made for a small range
sensor = 1
joystick_dead_zone_deg = 3.0
joystick_px_per_s_per_deg = 60.0
dwell_s = 1.0
max_speed_px_per_s = 3000.0
dwell_radius_px = 10.0
dwell_pause_s = 0.5
[sensitivity]
scale_from_rom = true
screen_fraction_of_rom = 0.6   # the caregiver tuned it for a small range
"""


def test_a_user_with_30_percent_range_reaches_the_corners_and_clicks_32px_targets(tmp_path, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    reach = tuple(0.3 * r for r in NORMAL_REACH_DEG)  # 21, 15 and 13.5 degrees either way
    rom_dir = tmp_path / "users" / "p" / "rom"
    rom_dir.mkdir(parents=True)
    axes = [{"name": n, "min_deg": -r, "max_deg": r, "comfortable_min_deg": -r,
             "comfortable_max_deg": r, "repetitions": 3} for n, r in zip(("turn", "nod", "tilt"), reach)]
    (rom_dir / "rom-head-20261213-080000.json").write_text(json.dumps({"axes": axes}))
    path = tmp_path / "dwell.toml"
    path.write_text(PROFILE)
    out = io.StringIO()
    backend = DryRunOutput(out)
    events = EventStream()
    built = live_session.build(schema.load(str(path)), user="p", backend=backend, events=events,
                       simulated_seed=3)
    gains = (built.pipeline.pointer.settings.gain_x_px_per_deg,
             built.pipeline.pointer.settings.gain_y_px_per_deg)
    assert abs(gains[0] - 1920 / (0.6 * 42)) < 0.01  # from the ROM, not the profile

    user = PointingUser([0.95 * reach[2], 0.95 * reach[1]], joystick=(3.0, 60.0), seed=3)
    system = WispSystem(SimulationSettings(n_wisps=1, seed=3), motions={1: user})
    decoder = StreamDecoder()
    rng = np.random.default_rng(7)
    corners = [(16, 16), (1903, 16), (1903, 1063), (16, 1063)]
    anywhere = [(int(x), int(y)) for x, y in zip(rng.integers(16, 1904, 8), rng.integers(16, 1064, 8))]
    targets = corners + anywhere
    dt = system.frame_period_host_s
    t, host = 0.0, 0.0
    hits, clicks_seen = [], 0
    for target in targets:
        deadline = t + 30.0
        while t < deadline:
            user.see(t, (backend.x_px, backend.y_px))
            user.plan(t, dt, target if t > 1.5 else (backend.x_px, backend.y_px))
            step = system.step(1)
            host += dt
            built.pipeline.process(decoder.feed(step.data, host))
            t += dt
            downs = [json.loads(line) for line in out.getvalue().splitlines()
                     if '"button"' in line and '"down": true' in line]
            if len(downs) > clicks_seen:
                clicks_seen = len(downs)
                click = downs[-1]
                if abs(click["x_px"] - target[0]) <= 16 and abs(click["y_px"] - target[1]) <= 16:
                    hits.append((target, round(t, 1)))
                    break
    assert [h[0] for h in hits] == targets, (hits, (backend.x_px, backend.y_px))
    assert not events.counts["safety"]  # nothing was held or released on the way
    print(f"pointing: {len(targets)} targets in {t:.1f} s of simulated time")
