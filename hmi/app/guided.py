"""The guided sessions, wired: live magnetometer calibration, range of motion, gesture
recording. Each reads its source through the ``stream`` loop and hands the samples to its
stage (the simulated users who stand in for real ones are in ``hmi.simulator``)."""

from __future__ import annotations

import os
import time

import numpy as np
from rich.console import Console

from hmi.app.data_home import user_paths
from hmi.app.sources import open_source
from hmi.app.streaming import stream
from hmi.errors import HmiError, SessionCut, SourceError
from hmi.files import atomic_write
from hmi.io.sources import Source


def _cut_reason(result, elapsed_s: float) -> str:
    """Why a guided session ended before its plan: the user, or the source."""
    how = "interrupted" if result.interrupted else "the source ended"
    return f"{how} after {elapsed_s:.0f} s of the session"


def _no_samples(result, sensor: int) -> HmiError:
    """Nothing of the sensor arrived: interrupted before it did, or a wrong sensor id."""
    if result.interrupted:
        return SessionCut("interrupted before any sample arrived", ["nothing kept"], True)
    return SourceError(f"no samples of WISP {sensor} arrived: check the sensor id")


def run_calibrate_mag_live(*, url: str, sensor: int, seconds: float, csv_out: str,
                           console: Console, stop=None) -> str:
    """Read one WISP while the user rotates it, showing per axis how close it has come to
    magnetic north; then save what was read as a recording for ``hmi calibrate mag``.
    ``stop`` (a threading.Event) ends the rotation early, as Ctrl-C does."""
    from hmi.calibration.magnetometer import MinMaxCalibrator
    from hmi.calibration.recording_csv import write_recording_csv
    from hmi.io.recording import join_blocks

    blocks = []
    source = open_source(url)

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
           sinks=[collect], render=render, stop=stop)
    if not blocks:
        raise SourceError(f"no samples of sensor {sensor} arrived from {url}: check the "
                          "sensor id (hmi demo shows the ids) and that it is switched on")
    joined = join_blocks(blocks, sensor)
    write_recording_csv(csv_out, joined.t_s, joined.counts)
    return csv_out


def run_rom(*, source: Source, sensor: int, site_name: str, calibration, user: str,
            console: Console, stop=None) -> list[str]:
    """The guided ROM session: prompts by phase, then alignment, neutral, ranges; stored
    with the user's data. ``stop`` (a threading.Event) ends it early, as Ctrl-C does."""
    from hmi.calibration.apply import StreamCalibrator
    from hmi.fusion.body import AnatomicalAngles, BodySite, align_from_guided_step
    from hmi.fusion.orientation import FusionStage
    from hmi.fusion.rom import axis_range, complete_phases, phase_at, phase_slices, protocol, save_rom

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

    result = stream(source, console=console, title="range of motion", sinks=[collect],
                    render=render, seconds=sum(p.duration_s for p in phases) + 5.0, stop=stop)
    if not got:
        raise _no_samples(result, sensor)
    t_s = np.concatenate([o.t_s for _, o in got])
    q = np.concatenate([o.q_wxyz for _, o in got])
    gyro = np.concatenate([o.gyro_dps for _, o in got])
    acc = np.concatenate([c.acc_mps2 for c, _ in got])
    done = complete_phases(phases, t_s[-1] - t_s[0])
    measured = [i for i, name in enumerate(site.angle_names) if f"range {name}" in done]
    whole = len(measured) == len(site.angle_names)
    why = _cut_reason(result, t_s[-1] - t_s[0])
    if not {"neutral", "align"} <= done or not measured:
        raise SessionCut(f"{why}, before the neutral pose, the alignment move and one range "
                         "were done: nothing kept; run hmi rom again", ["nothing kept"],
                         result.interrupted)
    parts = phase_slices(phases, t_s)
    alignment = align_from_guided_step(site, acc[parts["neutral"]], gyro[parts["align"]], "Y")
    angles = AnatomicalAngles(alignment)
    angles.capture_neutral(q[parts["neutral"]])
    deg = angles.angles_deg(q)
    rate = 1.0 / np.median(np.diff(t_s))
    ranges = [axis_range(site.angle_names[i], deg[parts[f"range {site.angle_names[i]}"], i], rate)
              for i in measured]
    folder = str(user_paths(user).ensure("rom"))
    # the alignment is this sensor's on this body: the live run uses it for the same sensor only
    measured_with = {"id": sensor, "device": calibration.device}
    path, png = save_rom(folder, site.label, ranges, {**alignment.to_dict(), "sensor": measured_with},
                         t_s, deg, site.angle_names, complete=whole)
    lines = [f"{r.name:>10s}: {r.min_deg:+6.1f} to {r.max_deg:+6.1f} deg; comfortable "
             f"{r.comfortable_min_deg:+6.1f} to {r.comfortable_max_deg:+6.1f}" for r in ranges]
    lines.append(f"saved {path} and {png}")
    if not whole:
        missing = [n for i, n in enumerate(site.angle_names) if i not in measured]
        raise SessionCut(f"{why}: kept the range of {', '.join(r.name for r in ranges)} as a "
                         f"partial session; not measured: {', '.join(missing)} (the pointer's gains "
                         "use complete sessions only: run hmi rom again)", lines, result.interrupted)
    return lines


def run_record_gestures(*, source: Source, sensor: int, calibration, slots, folder: str,
                        review, console: Console, stop=None) -> list[str]:
    """Record a guided session into a dataset folder; ``review(label, index, faults,
    warnings)`` returns 'keep', 'delete' or a new label for each take (faults: the take is
    unusable as recorded; warnings: it may not be what was meant). ``stop`` (a
    threading.Event) ends it early, as Ctrl-C does: the complete takes are kept."""
    from hmi.calibration.apply import StreamCalibrator
    from hmi.recognition.recording_session import (
        complete_slots,
        cut_session,
        describe_slots,
        prompt_at,
        take_csv,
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

    result = stream(source, console=console, title="recording gestures", sinks=[collect],
                    render=render, seconds=slots[-1].start_s + slots[-1].duration_s + 5.0, stop=stop)
    if not got:
        raise _no_samples(result, sensor)
    t = np.concatenate([b.t_s for b in got])
    recorded = complete_slots(slots, t[-1] - t[0])
    from hmi.fusion.noise_settings import gyro_range_dps

    cuts = cut_session(recorded, t - t[0], np.concatenate([b.acc_mps2 for b in got]),
                       np.concatenate([b.gyro_dps for b in got]), 0.97 * gyro_range_dps(calibration))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    kept, dropped = [], []
    for cut in cuts:
        label = cut.slot.label
        if cut.slot.kind == "take":
            verdict = review(label, cut.slot.index, cut.faults, cut.warnings)
            if verdict == "delete":
                dropped.append(f"{label} take {cut.slot.index + 1}")
                continue
            label = verdict if verdict != "keep" else label
        folder_of = os.path.join(folder, label)
        os.makedirs(folder_of, exist_ok=True)
        name = f"{cut.slot.kind}-{stamp}-{cut.slot.index:02d}.csv"
        k = 1
        while os.path.exists(os.path.join(folder_of, name)):  # two sessions in one second
            k += 1
            name = f"{cut.slot.kind}-{stamp}-{cut.slot.index:02d}-{k}.csv"
        atomic_write(os.path.join(folder_of, name), take_csv(cut.t_s, cut.x))
        kept.append(os.path.join(label, name))
    lines = [f"kept {len(kept)} recordings in {folder}" + (":" if kept else ""),
             *(f"  {name}" for name in kept)]
    if dropped:
        lines += ["not kept (record them again with --gestures LABEL --takes N):", *dropped]
    if len(recorded) < len(slots):
        missing = describe_slots(slots[len(recorded):])
        raise SessionCut(f"{_cut_reason(result, t[-1] - t[0])}: not recorded: {missing}; the "
                         "complete ones above are kept (record the rest in a new session)", lines,
                         result.interrupted)
    return lines


def rom_source_and_calibration(*, site_name: str, sensor: int, seed: int, simulate: bool,
                               source_url: str | None, cal_path: str | None, realtime: bool = True):
    """The source and calibration of a range-of-motion session: with ``simulate`` a simulated
    user who follows the session's phases (reaching 50, 35 and 25 degrees), else the source."""
    from hmi.fusion.body import BodySite
    from hmi.fusion.rom import protocol

    site = BodySite.named(site_name)

    def simulated():
        from hmi.simulator.guided_users import simulated_rom_source

        return simulated_rom_source(seed=seed, sensor=sensor, site=site, phases=protocol(site.angle_names),
                                    reach_deg=(50.0, 35.0, 25.0), realtime=realtime)[0]

    return session_source_and_calibration(source_url=source_url, cal_path=cal_path, simulate=simulate,
                                          seed=seed, sensor=sensor, simulated=simulated)


def session_source_and_calibration(*, source_url: str | None, cal_path: str | None,
                                   simulate: bool, seed: int, sensor: int, simulated):
    """The source and the sensor's calibration for a guided session: with ``simulate``, the
    simulated user (``simulated()`` builds the source) and the simulated WISP calibrated on
    the simulated rigs (or ``cal_path``); otherwise ``source_url`` and ``cal_path``, both
    required."""
    from hmi.calibration import calibration_file as cf

    if simulate:
        from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp

        calibration = cf.load(cal_path) if cal_path else calibrate_simulated_wisp(seed, sensor)
        return simulated(), calibration
    if not source_url:
        raise HmiError("give --source URL and --cal CAL.json (or --simulate)")
    source = open_source(source_url)
    if cal_path:
        calibration = cf.load(cal_path)
        device = getattr(source, "devices", None) is not None
        if device:
            source.open()
            info = source.devices.get(sensor)
            if info is not None:
                cf.check_device(calibration, cal_path, info.kind, info.serial)
        return source, calibration
    if getattr(source, "devices", None) is None:
        raise HmiError("give --cal CAL.json: this source's sensors do not calibrate themselves")
    source.open()  # a controller, a phone, a board: its own calibration
    info = source.devices.get(sensor)
    if info is None:
        source.close()
        raise HmiError(f"the source's sensor is {', '.join(map(str, source.devices)) or 'none'}, not "
                       f"{sensor}: give --sensor with its id")
    from hmi.calibration.device_calibration import from_device

    return source, from_device(info.kind, info.serial, info.calibration, sensor)
