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
           render: Callable | None = None, poll_s: float = _POLL_S) -> StreamResult:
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
                batch = source.poll(poll_s)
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


@contextmanager
def simulated_base_station(system: WispSystem, record_path: str | None, console: Console):
    """A simulated base station on a pseudo-terminal, streaming in real time from when a
    reader opens it. Yields (port, source for its path, sinks: the --record log's or none);
    stops the streamer, closes the port and the log at the end."""
    with tempfile.TemporaryDirectory(prefix="wisp-demo-") as folder:
        link = os.path.join(folder, "base-station")
        writer = LogWriter(record_path, source=link) if record_path else None  # refuses first
        port = PseudoTerminalPort(link)
        port.open()
        streamer = RealTimeStreamer(system, port)
        hardware_stop = threading.Event()
        hardware = threading.Thread(target=streamer.run, args=(hardware_stop,),
                                    name="simulated-base-station", daemon=True)
        hardware.start()
        source = source_for_url(port.path)
        try:
            yield port, source, [_log_sink(writer, source)] if writer else []
        finally:
            hardware_stop.set()
            hardware.join(timeout=2.0)
            port.close()
            if writer:
                writer.close(source.counters, time.monotonic())
                console.print(f"recorded to {record_path}")


def run_monitor(*, seconds: float | None, n_wisps: int, seed: int, packet_loss: float,
                byte_error_rate: float, record_path: str | None, console: Console) -> StreamResult:
    """Simulated WISPs on a pseudo-terminal -> the real serial reader -> decoder -> view."""
    settings = SimulationSettings(n_wisps=n_wisps, seed=seed, packet_loss=packet_loss,
                                  byte_error_rate=byte_error_rate)
    with simulated_base_station(WispSystem(settings), record_path, console) as (port, source, sinks):
        console.print(f"simulated base station with {n_wisps} WISPs on {port.device} "
                      f"(link {port.path}); Ctrl-C stops")
        return stream(source, console=console, title="wisp-hmi monitor: simulated WISPs",
                      seconds=seconds, sinks=sinks)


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
