"""The composition root: the one place that builds sources, decoder, log and view and wires
them together for each job. Everything below it gets what it needs passed in."""

from __future__ import annotations

import json
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from rich.console import Console
from rich.live import Live

from hmi.errors import HmiError, SourceError
from hmi.feedback.stream_view import StreamMonitor
from hmi.io.atomic_file import atomic_write
from hmi.io.csv_export import write_samples_csv
from hmi.io.recording import LogWriter, is_log, read_log
from hmi.io.sources import Source, source_for_url
from hmi.io.sources.scheme_replay import decode_capture
from hmi.paths import user_paths
from hmi.simulator.pty_port import PseudoTerminalPort
from hmi.simulator.streamer import RealTimeStreamer
from hmi.simulator.system import SimulationSettings, WispSystem

_POLL_S = 0.1
_VIEW_EVERY_S = 0.25
_PLAIN_EVERY_S = 1.0


@dataclass
class StreamResult:
    monitor: StreamMonitor
    source: Source
    elapsed_s: float


@contextmanager
def _stop_on_sigterm(stop: threading.Event):
    """SIGTERM ends the loop like Ctrl-C does, so that logs are closed properly."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def stream(source: Source, *, console: Console, title: str, seconds: float | None = None,
           sinks: list[Callable] = (), clock: Callable[[], float] = time.monotonic,
           stop: threading.Event | None = None, view: bool = True,
           render: Callable | None = None) -> StreamResult:
    """Open source, poll it until done, show the live view; sinks get (batch, now_s).
    ``render(now_s)``, when given, draws the view instead of the per-sensor table."""
    stop = stop or threading.Event()
    monitor = StreamMonitor()
    source.open()
    t0 = clock()
    live = Live(console=console, refresh_per_second=4, transient=False) \
        if view and console.is_terminal else None
    last_view = float("-inf")
    try:
        with _stop_on_sigterm(stop):
            if live:
                live.start()
            while not stop.is_set() and not source.finished:
                if seconds is not None and clock() - t0 >= seconds:
                    break
                batch = source.poll(_POLL_S)
                now = clock()
                monitor.update(batch, now)
                for sink in sinks:
                    sink(batch, now)
                for link in batch.links:
                    if not live and view:
                        console.print(f"link {link.kind}: {link.detail}")
                if live and now - last_view >= _VIEW_EVERY_S:
                    live.update(render(now) if render else monitor.table(source.counters, now, title))
                    last_view = now
                elif view and not live and now - last_view >= _PLAIN_EVERY_S:
                    text = render(now) if render else monitor.summary(source.counters, now)
                    console.print(f"{now - t0:6.1f} s  {text}" if isinstance(text, str) else text)
                    last_view = now
    except KeyboardInterrupt:
        pass
    finally:
        if live:
            live.update(render(clock()) if render else monitor.table(source.counters, clock(), title))
            live.stop()
        source.close()
    return StreamResult(monitor, source, clock() - t0)


def _log_sink(writer: LogWriter, source: Source):
    return lambda batch, now: writer.write(batch, now, source.counters)


def default_recording_path(user: str) -> str:
    folder = user_paths(user).ensure("recordings")
    return str(folder / time.strftime("%Y%m%d-%H%M%S.wlog"))


def run_demo(*, seconds: float | None, n_wisps: int, seed: int, packet_loss: float,
             byte_error_rate: float, record_path: str | None, console: Console) -> StreamResult:
    """Simulated WISPs on a pseudo-terminal -> the real serial reader -> decoder -> view."""
    settings = SimulationSettings(n_wisps=n_wisps, seed=seed, packet_loss=packet_loss,
                                  byte_error_rate=byte_error_rate)
    with tempfile.TemporaryDirectory(prefix="wisp-demo-") as folder:
        port = PseudoTerminalPort(os.path.join(folder, "base-station"))
        port.open()
        streamer = RealTimeStreamer(WispSystem(settings), port)
        hardware_stop = threading.Event()
        hardware = threading.Thread(target=streamer.run, args=(hardware_stop,),
                                    name="simulated-base-station", daemon=True)
        hardware.start()
        console.print(f"simulated base station with {n_wisps} WISPs on {port.device} "
                      f"(link {port.path}); Ctrl-C stops")
        source = source_for_url(port.path)
        writer = LogWriter(record_path, source=port.path) if record_path else None
        try:
            return stream(source, console=console, title="wisp-hmi demo: simulated WISPs",
                          seconds=seconds, sinks=[_log_sink(writer, source)] if writer else [])
        finally:
            hardware_stop.set()
            hardware.join(timeout=2.0)
            port.close()
            if writer:
                writer.close(source.counters, time.monotonic())
                console.print(f"recorded to {record_path}")


def run_record(*, url: str, out: str | None, user: str, seconds: float | None, force: bool,
               console: Console) -> StreamResult:
    """Read a source and log everything it gives."""
    path = out or default_recording_path(user)
    source = source_for_url(url)
    writer = LogWriter(path, source=url, overwrite=force)
    try:
        console.print(f"recording {url} to {path}; Ctrl-C stops")
        result = stream(source, console=console, title=f"recording {url}", seconds=seconds,
                        sinks=[_log_sink(writer, source)])
    finally:
        writer.close(source.counters, time.monotonic())
    console.print(f"recorded {result.elapsed_s:.1f} s to {path}: "
                  f"{result.monitor.summary(source.counters, time.monotonic())}")
    return result


def run_replay(*, path: str, fast: bool, console: Console, view: bool = True) -> StreamResult:
    source = source_for_url(f"replay:{path}", realtime=not fast)
    result = stream(source, console=console, title=f"replay of {path}", view=view)
    damaged = getattr(source, "damaged_bytes", 0)
    if damaged:
        console.print(f"{damaged} bytes of {path} could not be read (the recording was "
                      "interrupted or damaged); everything else was replayed")
    return result


def load_samples(path: str):
    """All samples of a log or a byte capture."""
    if not os.path.isfile(path):
        raise SourceError(f"no file at {path}: give a log from `hmi record` or a capture "
                          "from `hmi simulate --out`")
    if is_log(path):
        log = read_log(path)
        return log.blocks, log.damaged_bytes
    blocks, counters = decode_capture(path)
    if not counters.sensors:
        raise SourceError(f"{path} holds no WISP packets: it is neither a wisp-hmi log nor a "
                          "byte capture of the base station")
    return blocks, 0


def run_export(*, path: str, csv_path: str, console: Console,
               cal_paths: list[str] = ()) -> int:
    blocks, damaged = load_samples(path)
    columns, extra = (), None
    if cal_paths:
        columns, extra = _calibrated_columns(blocks, cal_paths, console)
    rows = write_samples_csv(csv_path, blocks, extra_columns=columns, extra=extra)
    note = f" ({damaged} unreadable bytes skipped)" if damaged else ""
    console.print(f"wrote {rows} rows to {csv_path}{note}")
    return rows


def _calibrated_columns(blocks, cal_paths, console):
    """Calibrated columns for the export, per block; each calibration file names its
    sensor. Sensors without a calibration get empty cells."""
    from hmi.calibration import calibration_file as cf
    from hmi.calibration.apply import CALIBRATED_COLUMNS, calibrate_recording
    from hmi.calibration.recording_csv import RawRecording
    from hmi.io.recording import join_blocks

    cals = {}
    for cal_path in cal_paths:
        cal = cf.load(cal_path)
        if cal.sensor_id is None:
            raise HmiError(f"{cal_path} does not say which sensor it is for: calibrate with "
                           "--sensor ID, or export that sensor alone")
        cals[int(cal.sensor_id)] = cal
    columns = tuple(c for names in CALIBRATED_COLUMNS.values() for c in names)
    per_sensor = {}
    for sid, cal in cals.items():
        mine = [b for b in blocks if b.sensor_id == sid]
        if not mine:
            console.print(f"sensor {sid} (from its calibration file) is not in the recording")
            continue
        joined = join_blocks(mine, sid)
        rec = RawRecording.from_counts(f"sensor {sid}", joined.t_s, joined.counts)
        arrays, notes = calibrate_recording(cal, rec)
        for note in notes:
            console.print(f"sensor {sid}: {note}")
        values = np.full((len(joined), len(columns)), np.nan)
        for section, names in CALIBRATED_COLUMNS.items():
            if section in arrays:
                at = columns.index(names[0])
                values[:, at:at + 3] = arrays[section]
        per_sensor[sid] = iter(np.split(values, np.cumsum([len(b) for b in mine])[:-1]))
    extra = [next(per_sensor[b.sensor_id]) if b.sensor_id in per_sensor
             else np.full((len(b), len(columns)), np.nan) for b in blocks]
    return columns, extra


def run_simulate_capture(*, out: str, seconds: float, settings: SimulationSettings,
                         console: Console, steps_per_write: int = 20) -> None:
    """Write a byte capture (as fast as possible) and the ground truth beside it."""
    if seconds <= 0:
        raise HmiError("--seconds must be positive for a capture")
    system = WispSystem(settings)
    n_frames = int(round(seconds / system.frame_period_host_s))
    data = bytearray()
    truth_rows = []
    done = 0
    while done < n_frames:
        n = min(steps_per_write, n_frames - done)
        step = system.step(n)
        data += step.data
        for sid, t in step.truth.items():
            index = step.first_frame * 2 + np.arange(len(t.t_s))
            truth_rows.append(np.column_stack([
                t.t_s, np.full(len(t.t_s), sid), index, t.q_wxyz, t.gyro_dps, t.acc_mps2,
                t.mag_ut]))
        done += n
    atomic_write(out, [bytes(data)], binary=True)
    table = np.concatenate(truth_rows)
    table = table[np.lexsort((table[:, 1], table[:, 0]))]
    header = ("t_s,sensor,sample_index,q_w,q_x,q_y,q_z,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
              "acc_x_mps2,acc_y_mps2,acc_z_mps2,mag_x_ut,mag_y_ut,mag_z_ut\n")
    fmt = "%.4f,%d,%d" + ",%.7f" * 4 + ",%.5f" * 9
    atomic_write(out + ".truth.csv", [header, *(fmt % tuple(r) + "\n" for r in table)])
    atomic_write(out + ".truth.json", [json.dumps(system.ground_truth_dict(), indent=2)])
    console.print(f"wrote {len(data)} bytes ({n_frames} frames x {settings.n_wisps} WISPs) to "
                  f"{out}; ground truth in {out}.truth.csv and {out}.truth.json")


def run_simulate_port(*, settings: SimulationSettings, seconds: float | None,
                      link: str | None, console: Console) -> None:
    """Serve the simulated base station on a pseudo-terminal until Ctrl-C (or seconds)."""
    port = PseudoTerminalPort(link)
    port.open()
    stop = threading.Event()
    try:
        console.print(port.path, highlight=False)
        console.print(f"simulated base station, {settings.n_wisps} WISPs: open the path above "
                      "with `hmi record --source PATH` (Ctrl-C stops)", style="dim")
        with _stop_on_sigterm(stop):
            try:
                RealTimeStreamer(WispSystem(settings), port).run(stop, seconds)
            except KeyboardInterrupt:
                pass
    finally:
        port.close()
        if link:
            port.remove_link()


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
    """Record a guided session into a dataset folder; ``review(label, index, problems)``
    returns 'keep', 'delete' or a new label for each take."""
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
            problems = movement_checks(ts, xs[:, 3:6]) + similar.get((label, slot.index), [])
            verdict = review(label, slot.index, problems)
            if verdict == "delete":
                dropped.append(f"{label} take {slot.index + 1}: {', '.join(problems) or 'deleted'}")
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
