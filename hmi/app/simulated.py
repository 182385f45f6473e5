"""The simulated hardware, wired for the jobs that serve it: a simulated base station on a
pseudo-terminal read by the real reader (``hmi monitor``, the demo), a base station for
another program to open (``hmi simulate``), a byte capture with its truth (``hmi simulate
--out``). Only these jobs import the simulator's pseudo-terminal (Unix only)."""

from __future__ import annotations

import os
import tempfile
import threading
import time
from contextlib import contextmanager

from rich.console import Console

from hmi.app.sources import open_source
from hmi.app.streaming import StreamResult, log_sink, stop_on_sigterm, stream
from hmi.io.recording import LogWriter
from hmi.simulator.system import SimulationSettings, WispSystem


@contextmanager
def simulated_base_station(system: WispSystem, record_path: str | None, console: Console):
    """A simulated base station on a pseudo-terminal, streaming in real time from when a
    reader opens it. Yields (port, source for its path, sinks: the --record log's or none);
    stops the streamer, closes the port and the log at the end."""
    with tempfile.TemporaryDirectory(prefix="wisp-demo-") as folder:
        link = os.path.join(folder, "base-station")
        writer = LogWriter(record_path, source=link) if record_path else None  # refuses first
        from hmi.simulator.pty_port import PseudoTerminalPort
        from hmi.simulator.streamer import RealTimeStreamer

        port = PseudoTerminalPort(link)
        port.open()
        streamer = RealTimeStreamer(system, port)
        hardware_stop = threading.Event()
        hardware = threading.Thread(target=streamer.run, args=(hardware_stop,),
                                    name="simulated-base-station", daemon=True)
        hardware.start()
        source = open_source(port.path)
        try:
            yield port, source, [log_sink(writer, source)] if writer else []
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


def run_simulate_capture(*, out: str, seconds: float, settings: SimulationSettings,
                         console: Console, steps_per_write: int = 20) -> None:
    """Write a byte capture (as fast as possible) and the ground truth beside it."""
    from hmi.simulator.capture import write_capture

    n_bytes, n_frames = write_capture(out, seconds, settings, steps_per_write)
    console.print(f"wrote {n_bytes} bytes ({n_frames} frames x {settings.n_wisps} WISPs) to "
                  f"{out}; ground truth in {out}.truth.csv and {out}.truth.json")


def run_simulate_port(*, settings: SimulationSettings, seconds: float | None,
                      link: str | None, console: Console) -> None:
    """Serve the simulated base station on a pseudo-terminal until Ctrl-C (or seconds)."""
    from hmi.simulator.pty_port import PseudoTerminalPort
    from hmi.simulator.streamer import RealTimeStreamer

    port = PseudoTerminalPort(link)
    port.open()
    stop = threading.Event()
    try:
        console.print(port.path, highlight=False)
        console.print(f"simulated base station, {settings.n_wisps} WISPs: open the path above "
                      "with `hmi record --source PATH` (Ctrl-C stops)", style="dim")
        with stop_on_sigterm(stop):
            try:
                RealTimeStreamer(WispSystem(settings), port).run(stop, seconds)
            except KeyboardInterrupt:
                pass
    finally:
        port.close()
        if link:
            port.remove_link()
