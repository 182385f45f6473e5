"""Guided sessions and simulated users, wired: live magnetometer calibration, range of
motion, gesture recording, and the simulated WISPs and users that stand in for real ones.
Part of the composition root with app.py (whose ``stream`` loop they use)."""

from __future__ import annotations

import os
import time

import numpy as np
from rich.console import Console

from hmi.app import stream
from hmi.errors import HmiError, SourceError
from hmi.io.atomic_file import atomic_write
from hmi.io.sources import Source, source_for_url
from hmi.paths import user_paths
from hmi.simulator.system import SimulationSettings, WispSystem


def run_calibrate_mag_live(*, url: str, sensor: int, seconds: float, csv_out: str,
                           console: Console) -> str:
    """Read one WISP while the user rotates it, showing per axis how close it has come to
    magnetic north; then save what was read as a recording for ``hmi calibrate mag``."""
    from hmi.calibration.magnetometer import MinMaxCalibrator
    from hmi.calibration.recording_csv import write_recording_csv
    from hmi.io.recording import join_blocks

    blocks = []
    source = source_for_url(url)

    def collect(batch, _now):
        blocks.extend(b for b in batch.blocks if b.sensor_id == sensor)

    def render(_now):
        n = sum(len(b) for b in blocks)
        if n < 40:
            return f"waiting for sensor {sensor}: {n} samples"
        counts = np.concatenate([b.mag_counts for b in blocks]).astype(float)
        try:
            coverage = MinMaxCalibrator().fit(counts).coverage_
        except HmiError as exc:
            return f"{n} samples; {exc}"
        parts = [f"{k} {v:4.1f} deg {'ok' if v < 3 else 'point it north'}" for k, v in coverage.items()]
        return f"{n} samples; closest to north: " + " | ".join(parts)

    console.print(f"rotate WISP {sensor}: point each axis north and south (the field dips "
                  "steeply), then tumble it; Ctrl-C when every axis says ok")
    stream(source, console=console, title="magnetometer coverage", seconds=seconds,
           sinks=[collect], render=render)
    if not blocks:
        raise SourceError(f"no samples of sensor {sensor} arrived from {url}: check the "
                          "sensor id (hmi demo shows the ids) and that it is switched on")
    joined = join_blocks(blocks, sensor)
    write_recording_csv(csv_out, joined.t_s, joined.counts)
    return csv_out


def calibrate_simulated_wisp(seed: int, sensor: int, pendulum_orientations=(0, 3, 6, 9, 12, 15)):
    """Calibrate a simulated WISP the way a clinic would, on the simulated rigs (fixture,
    pendulum runs, guided hand rotation aligned to the accelerometer)."""
    from hmi.calibration.accelerometer import NineParameterCalibrator, find_poses
    from hmi.calibration.calibration_file import SensorCalibration, WispCalibration
    from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
    from hmi.calibration.magnetometer import EllipsoidCalibrator, align_to_accelerometer
    from hmi.calibration.recording_csv import EncoderRecording, RawRecording
    from hmi.simulator import rigs

    def raw(run):
        return RawRecording.from_counts("rig", run.t_s, run.counts)

    fixture = rigs.static_fixture(seed, sensor)
    poses = find_poses(raw(fixture))
    a = NineParameterCalibrator().fit(poses.mean_counts)
    acc = SensorCalibration(a.bias_counts_, a.matrix_, "m/s^2", a.model, a.residual_rms_mps2)
    runs = [rigs.pendulum_run(seed, sensor, k) for k in pendulum_orientations]
    gyro = PendulumCalibrator(acc).fit(
        [PendulumRun(raw(p), EncoderRecording("enc", p.encoder_t_s, p.encoder_angle_deg))
         for p in runs]).calibration(["simulated pendulum"])
    hand = rigs.hand_rotation(seed, sensor, feedback=True)
    el = EllipsoidCalibrator().fit(hand.counts[:, 6:9])
    up = np.array([acc.apply(fixture.counts[x:y, :3]).mean(0) for x, y in poses.intervals])
    mu = np.array([el.transform(fixture.counts[x:y, 6:9]).mean(0) for x, y in poses.intervals])
    rotation, _ = align_to_accelerometer(mu, up)
    mag = SensorCalibration(el.bias_counts_, rotation @ el.matrix_, "normalised", el.model,
                            el.residual_rms)
    return WispCalibration(sensor, {"accelerometer": acc, "gyroscope": gyro, "magnetometer": mag})


def simulated_rom_source(*, seed: int, sensor: int, site, phases, reach_deg, realtime: bool):
    """A simulated user who follows the ROM session's prompts, the WISP strapped on at a
    random angle (so the guided alignment has something to find)."""
    from scipy.spatial.transform import Rotation

    from hmi.io.sources.scheme_sim import SimulatedSource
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


def run_rom(*, source: Source, sensor: int, site_name: str, calibration, user: str,
            console: Console) -> list[str]:
    """The guided ROM session: prompts by phase, then alignment, neutral, ranges; stored
    with the user's data."""
    from hmi.calibration.apply import StreamCalibrator
    from hmi.fusion.body import AnatomicalAngles, BodySite, align_from_guided_step
    from hmi.fusion.orientation import FusionStage
    from hmi.fusion.rom import axis_range, phase_at, phase_slices, protocol, save_rom

    site = BodySite.named(site_name)
    phases = protocol(site.angle_names)
    calibrate, fuse = StreamCalibrator({sensor: calibration}), FusionStage()
    got = []
    start = {}

    def collect(batch, now):
        for block in batch.blocks:
            if block.sensor_id != sensor:
                continue
            cal = calibrate.process(block)
            got.append((cal, fuse.process(cal)))
            start.setdefault("t", now)

    def render(now):
        if "t" not in start:
            return f"waiting for WISP {sensor}"
        phase, left = phase_at(phases, now - start["t"])
        return f"[{phase.name}] {phase.prompt} ({left:4.1f} s)"

    stream(source, console=console, title="range of motion", sinks=[collect], render=render,
           seconds=sum(p.duration_s for p in phases) + 5.0)
    if not got:
        raise SourceError(f"no samples of WISP {sensor} arrived: check the sensor id")
    t_s = np.concatenate([o.t_s for _, o in got])
    q = np.concatenate([o.q_wxyz for _, o in got])
    gyro = np.concatenate([o.gyro_dps for _, o in got])
    acc = np.concatenate([c.acc_mps2 for c, _ in got])
    parts = phase_slices(phases, t_s)
    alignment = align_from_guided_step(site, acc[parts["neutral"]], gyro[parts["align"]], "Y")
    angles = AnatomicalAngles(alignment)
    angles.capture_neutral(q[parts["neutral"]])
    deg = angles.angles_deg(q)
    rate = 1.0 / np.median(np.diff(t_s))
    ranges = [axis_range(name, deg[parts[f"range {name}"], i], rate)
              for i, name in enumerate(site.angle_names)]
    folder = str(user_paths(user).ensure("rom"))
    path, png = save_rom(folder, site.label, ranges, alignment.to_dict(), t_s, deg, site.angle_names)
    lines = [f"{r.name:>10s}: {r.min_deg:+6.1f} to {r.max_deg:+6.1f} deg; comfortable "
             f"{r.comfortable_min_deg:+6.1f} to {r.comfortable_max_deg:+6.1f}" for r in ranges]
    return [*lines, f"saved {path} and {png}"]


def simulated_recording_source(*, seed: int, sensor: int, slots, realtime: bool):
    """A simulated user who follows the recording session's prompts (a short reaction
    time after each 'now'), rests, then goes about ordinary activity."""
    from hmi.io.sources.scheme_sim import SimulatedSource
    from hmi.simulator.gestures import GestureSession, SimulatedUser, perform
    from hmi.simulator.motion import Delayed, activity_session

    rng = np.random.default_rng([seed, sensor, 88])
    user = SimulatedUser.draw(np.random.default_rng([seed, 42]))
    performances = [perform(s.label, s.start_s + rng.uniform(0.3, 0.6), user, rng)
                    for s in slots if s.kind == "take"]
    activity = next(s for s in slots if s.kind == "activity")
    background = Delayed(activity_session(rng, activity.duration_s, reach_deg=(25.0, 12.0, 8.0)),
                         activity.start_s)
    motion = GestureSession(performances, user, rng, background=background)
    system = WispSystem(SimulationSettings(n_wisps=1, seed=seed, first_sensor_id=sensor),
                        motions={sensor: motion})
    total = slots[-1].start_s + slots[-1].duration_s + 1.0
    return SimulatedSource(system, seconds=total, realtime=realtime)


def run_record_gestures(*, source: Source, sensor: int, calibration, slots, folder: str,
                        review, console: Console) -> list[str]:
    """Record a guided session into a dataset folder; ``review(label, index, faults,
    warnings)`` returns 'keep', 'delete' or a new label for each take (faults: the take is
    unusable as recorded; warnings: it may not be what was meant)."""
    from hmi.calibration.apply import StreamCalibrator
    from hmi.recognition.features import default_spec
    from hmi.recognition.recording_session import (
        consistency_checks,
        movement_checks,
        prompt_at,
        take_features,
    )

    calibrate = StreamCalibrator({sensor: calibration})
    got, start = [], {}

    def collect(batch, now):
        for block in batch.blocks:
            if block.sensor_id == sensor:
                got.append(calibrate.process(block))
                start.setdefault("t", now)

    def render(now):
        return prompt_at(slots, now - start["t"]) if "t" in start else f"waiting for WISP {sensor}"

    stream(source, console=console, title="recording gestures", sinks=[collect], render=render,
           seconds=slots[-1].start_s + slots[-1].duration_s + 5.0)
    if not got:
        raise SourceError(f"no samples of WISP {sensor} arrived: check the sensor id")
    t = np.concatenate([b.t_s for b in got])
    t = t - t[0]
    acc = np.concatenate([b.acc_mps2 for b in got])
    gyro = np.concatenate([b.gyro_dps for b in got])
    x = np.hstack([acc, gyro])
    names = ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps"]
    spec = default_spec(names)
    order = [names.index(c) for c in spec.channels]
    cuts, feats = {}, {}
    for slot in slots:
        sel = (t >= slot.start_s - 0.5) & (t <= slot.start_s + slot.duration_s + 0.5)
        cuts[slot] = (t[sel], x[sel])
        if slot.kind == "take" and sel.sum() > 10:
            feats.setdefault(slot.label, []).append(take_features(t[sel], x[sel][:, order], spec))
    similar = consistency_checks(feats)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    kept, dropped = 0, []
    for slot, (ts, xs) in cuts.items():
        label = slot.label
        if slot.kind == "take":
            verdict = review(label, slot.index, movement_checks(ts, xs[:, 3:6]),
                             similar.get((label, slot.index), []))
            if verdict == "delete":
                dropped.append(f"{label} take {slot.index + 1}")
                continue
            label = verdict if verdict != "keep" else label
        folder_of = os.path.join(folder, label)
        os.makedirs(folder_of, exist_ok=True)
        name = f"{slot.kind}-{stamp}-{slot.index:02d}.csv"
        atomic_write(os.path.join(folder_of, name),
                     ["t_s," + ",".join(names) + "\n",
                      *(f"{a:.3f}," + ",".join(f"{v:.4f}" for v in row) + "\n"
                        for a, row in zip(ts, xs))])
        kept += 1
    lines = [f"kept {kept} recordings in {folder}"]
    if dropped:
        lines += ["not kept (record them again with --gestures LABEL --takes N):", *dropped]
    return lines


def session_source_and_calibration(args, simulated):
    """The source and the sensor's calibration for a guided session: with --simulate, the
    simulated user (``simulated()`` builds the source) and the simulated WISP calibrated on
    the simulated rigs (or --cal); otherwise --source and --cal, both required."""
    from hmi.calibration import calibration_file as cf

    if args.simulate:
        calibration = cf.load(args.cal) if args.cal else calibrate_simulated_wisp(args.seed, args.sensor)
        return simulated(), calibration
    if not args.source or not args.cal:
        raise HmiError("give --source URL and --cal CAL.json (or --simulate)")
    return source_for_url(args.source), cf.load(args.cal)
