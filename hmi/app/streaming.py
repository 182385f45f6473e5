"""The stream loop every job that reads a source runs (open, poll, sinks, live view, close on
any way out), and the recording jobs built on it: record, replay, export."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

from rich.console import Console
from rich.live import Live

from hmi.app.data_home import user_paths
from hmi.app.sources import open_source
from hmi.errors import HmiError, SourceError
from hmi.feedback.stream_view import StreamMonitor
from hmi.io.csv_export import write_samples_csv
from hmi.io.recording import LogWriter, is_log, read_log
from hmi.io.sources import Source
from hmi.io.sources.scheme_replay import decode_capture

_POLL_S = 0.1
_VIEW_EVERY_S = 0.25
_PLAIN_EVERY_S = 1.0


@dataclass
class StreamResult:
    """What a stream loop leaves: the per-sensor monitor, the source (with its counters) and the
    time it ran."""

    monitor: StreamMonitor
    source: Source
    elapsed_s: float
    interrupted: bool = False
    """Ctrl-C, SIGTERM or SIGHUP ended it (not its seconds, the source's end or the caller)."""


@contextmanager
def stop_on_sigterm(stop: threading.Event):
    """SIGTERM (and SIGHUP, the terminal closed, where there is one) ends the loop like Ctrl-C
    does, so that logs are closed and keys released properly; while inside, those signals
    only set ``stop`` - they never kill the process half-way through a cleanup."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    names = [s for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None]
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in names}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def stream(source: Source, *, console: Console, title: str, seconds: float | None = None,
           sinks: list[Callable] = (), clock: Callable[[], float] = time.monotonic,
           stop: threading.Event | None = None, view: bool = True,
           render: Callable | None = None, poll_s: float = _POLL_S,
           on_open: Callable[[], None] | None = None) -> StreamResult:
    """Open source, poll it until done, show the live view; sinks get (batch, now_s).
    ``render(now_s)``, when given, draws the view instead of the per-sensor table (None: nothing
    to show). ``on_open()`` runs once the source has opened, before the first poll."""
    own_stop = stop is None
    stop = stop or threading.Event()
    interrupted = False
    monitor = StreamMonitor()
    try:
        source.open()
        if on_open is not None:
            on_open()
    except BaseException:
        source.close()
        raise
    t0 = clock()
    live = Live(console=console, refresh_per_second=4, transient=False) \
        if view and console.is_terminal else None
    last_view = float("-inf")
    try:
        with stop_on_sigterm(stop):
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
                    shown = render(now) if render else monitor.table(source.counters, now, title)
                    live.update(shown if shown is not None else "")
                    last_view = now
                elif view and not live and now - last_view >= _PLAIN_EVERY_S:
                    text = render(now) if render else monitor.summary(source.counters, now)
                    if text is not None:  # render gives None: nothing to show now
                        console.print(f"{now - t0:6.1f} s  {text}" if isinstance(text, str) else text)
                    last_view = now
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if live:
            shown = render(clock()) if render else monitor.table(source.counters, clock(), title)
            live.update(shown if shown is not None else "")
            live.stop()
        source.close()
    # a stop nobody else holds was set by SIGTERM or SIGHUP
    return StreamResult(monitor, source, clock() - t0, interrupted or (own_stop and stop.is_set()))


def device_meta(source: Source) -> dict:
    """The log metadata naming a source's devices (a game controller: kind, serial and its
    start-up replies, so that a replay decodes and calibrates exactly as live)."""
    devices = getattr(source, "devices", None)
    if not devices:
        return {}
    from hmi.io.device_info import device_meta as meta

    return {"devices": {str(sid): meta(info) for sid, info in devices.items()}}


def log_sink(writer: LogWriter, source: Source):
    """A sink that writes every batch to the recording log."""
    return lambda batch, now: writer.write(batch, now, source.counters)


def default_recording_path(user: str) -> str:
    """A new log file name (date and time) in the user's recordings folder."""
    folder = user_paths(user).ensure("recordings")
    return str(folder / time.strftime("%Y%m%d-%H%M%S.wlog"))


def run_record(*, url: str, out: str | None, user: str, seconds: float | None, force: bool,
               console: Console) -> StreamResult:
    """Read a source and log everything it gives. The log is created once the source has
    opened: a source that cannot be opened leaves no file behind (and an existing one, even
    with ``force``, untouched)."""
    from hmi.files import check_output

    path = check_output(out, force=force) if out else default_recording_path(user)
    source = open_source(url)
    writers: list[LogWriter] = []

    def start_log() -> None:
        writers.append(LogWriter(path, source=url, overwrite=force, extra=device_meta(source)))
        console.print(f"recording {url} to {path}; Ctrl-C stops")

    def write(batch, now) -> None:
        writers[0].write(batch, now, source.counters)

    try:
        result = stream(source, console=console, title=f"recording {url}", seconds=seconds,
                        sinks=[write], on_open=start_log)
    finally:
        if writers:
            writers[0].close(source.counters, time.monotonic())
    console.print(f"recorded {result.elapsed_s:.1f} s to {path}: "
                  f"{result.monitor.totals(source.counters)}")
    return result


def run_replay(*, path: str, fast: bool, console: Console, view: bool = True) -> StreamResult:
    """Play a log or a byte capture back through the stream loop, in real time or as fast as
    possible; ends with the whole replay's totals."""
    source = open_source(f"replay:{path}", realtime=not fast)
    result = stream(source, console=console, title=f"replay of {path}", view=view)
    damaged = getattr(source, "damaged_bytes", 0)
    if damaged:
        console.print(f"{damaged} bytes of {path} could not be read (the recording was "
                      "interrupted or damaged); everything else was replayed")
    console.print(f"replayed {path}: {result.monitor.totals(source.counters)}")
    return result


def load_samples(path: str):
    """All samples of a log or a byte capture: (blocks, unreadable bytes, the devices the log
    names by sensor id)."""
    if not os.path.isfile(path):
        raise SourceError(f"no file at {path}: give a log from `hmi record` or a capture "
                          "from `hmi simulate --out`")
    if is_log(path):
        log = read_log(path)
        from hmi.io.device_info import logged_devices

        return log.blocks, log.damaged_bytes, logged_devices(log.meta) if log.reports else {}
    blocks, counters = decode_capture(path)
    if not counters.sensors:
        raise SourceError(f"{path} holds no WISP packets: it is neither a wisp-hmi log nor a "
                          "byte capture of the base station")
    return blocks, 0, {}


def run_export(*, path: str, csv_path: str, console: Console,
               cal_paths: list[str] = (), sensors: list[int] = ()) -> int:
    """Write a log or a byte capture as CSV (one row per sample), with calibrated columns for the
    sensors whose calibration files are given; ``sensors``: only theirs (default every sensor).
    Returns the number of rows."""
    blocks, damaged, devices = load_samples(path)
    if sensors:
        wanted, present = set(sensors), sorted({b.sensor_id for b in blocks})
        missing = sorted(wanted - set(present))
        if missing:
            raise HmiError(f"{path} has no samples of sensor {', '.join(map(str, missing))}: it holds "
                           f"{', '.join(map(str, present)) or 'none'}")
        blocks = [b for b in blocks if b.sensor_id in wanted]
    columns, extra = (), None
    if devices and not cal_paths:  # a controller's log: its own calibration, as when it was live
        from hmi.calibration.apply import calibrated_columns
        from hmi.calibration.device_calibration import from_device

        cals = {sid: from_device(d.kind, d.serial, d.calibration, sid) for sid, d in devices.items()}
        columns, extra, _ = calibrated_columns(blocks, cals)
        for sid, d in sorted(devices.items()):
            console.print(f"sensor {sid}: {d.kind} {d.serial}: {d.calibration.source}",
                          markup=False, highlight=False)
    if cal_paths:
        from hmi.calibration import calibration_file as cf
        from hmi.calibration.apply import calibrated_columns

        cals = {}
        for cal_path in cal_paths:
            cal = cf.load(cal_path)
            if cal.sensor_id is None:
                raise HmiError(f"{cal_path} does not say which sensor it is for: calibrate "
                               "again with --sensor ID")
            cals[int(cal.sensor_id)] = cal
        columns, extra, notes = calibrated_columns(blocks, cals)
        for note in notes:
            console.print(note, markup=False, highlight=False)
    rows = write_samples_csv(csv_path, blocks, extra_columns=columns, extra=extra)
    note = f" ({damaged} unreadable bytes skipped)" if damaged else ""
    console.print(f"wrote {rows} rows to {csv_path}{note}")
    return rows
