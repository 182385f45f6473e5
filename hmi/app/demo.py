"""``hmi demo``: the live pipeline on the embedded default - a simulated user on a simulated
base station (a pseudo-terminal read by the real reader), the bundled model, the default
profile."""

from __future__ import annotations

from rich.console import Console

from hmi import bundled
from hmi.app.live_session import resolve_profile, run_live
from hmi.app.simulated import simulated_base_station
from hmi.feedback.events import EventStream, describe
from hmi.simulator.head_user import demo_system


def run_demo_live(*, seconds: float | None, n_wisps: int, seed: int, output_name: str,
                  record_path: str | None, actions_path: str | None, console: Console,
                  profile: str = bundled.DEFAULT_PROFILE, user: str = "demo", packet_loss: float = 0.0,
                  byte_error_rate: float = 0.0, device: str | None = None) -> EventStream:
    """The live pipeline on the embedded default: a simulated user on a simulated base
    station (pseudo-terminal, the real reader), the bundled model, the default profile.
    ``device``: the user wears a simulated game controller of that kind instead, read through
    the ``hid:`` source behind hidapi's interface (docs/sensors.md)."""
    from hmi.output.choose import open_output
    from hmi.output.dry_run import DryRunOutput

    events = EventStream([lambda e: console.print(describe(e), markup=False, highlight=False)
                          if e.kind != "status" else None])
    actions = open(actions_path, "w", encoding="utf-8") if actions_path else None
    try:  # dry-run: on the console without the moves; to --actions with them
        backend = DryRunOutput(actions or _Echo(console), moves=actions is not None) \
            if output_name == "dry-run" else open_output(output_name)
        if device is not None:
            return _demo_on_controller(device, seed=seed, seconds=seconds, backend=backend,
                                       record_path=record_path, console=console, events=events,
                                       profile=profile, user=f"{user}-{device}",
                                       hotkeys=output_name != "dry-run")
        system = demo_system(seed, n_wisps, packet_loss=packet_loss,
                             byte_error_rate=byte_error_rate)
        with simulated_base_station(system, record_path, console) as (
                port, source, sinks):
            console.print(f"simulated base station with {n_wisps} WISPs on {port.device}; "
                          f"WISP 1 is on the demo user's head; output {backend.name}; Ctrl-C "
                          "stops", markup=False, highlight=False)
            return run_live(profile_path=resolve_profile(profile, user), source=source,
                            backend=backend, user=user, console=console, events=events,
                            seconds=seconds, simulated_seed=seed, sinks=sinks,
                            hotkeys=output_name != "dry-run")
    finally:
        if actions:
            actions.close()


def _demo_on_controller(device: str, *, seed: int, seconds, backend, record_path, console,
                        events, profile: str, user: str, hotkeys: bool) -> EventStream:
    """The demo on a simulated controller: the same ``hid:`` source, decoders and calibration
    path as a real controller's (a user of its own, so that its calibration file is the
    controller's)."""
    from hmi.app.sources import simulated_controller
    from hmi.app.streaming import device_meta, log_sink
    from hmi.io.recording import LogWriter

    source = simulated_controller({"device": device, "seed": seed}, f"sim:?device={device}")
    writer = None
    try:
        source.open()
        if record_path:
            writer = LogWriter(record_path, source=f"sim:?device={device}", extra=device_meta(source))
        console.print(f"a simulated {device} on the demo user's head, read through hid: (the "
                      f"decoders of a real one); output {backend.name}; Ctrl-C stops",
                      markup=False, highlight=False)
        return run_live(profile_path=resolve_profile(profile, user), source=source, backend=backend,
                        user=user, console=console, events=events, seconds=seconds,
                        sinks=[log_sink(writer, source)] if writer else [], hotkeys=hotkeys)
    finally:
        source.close()
        if writer is not None:
            writer.close(source.counters)


class _Echo:
    """The dry-run backend's lines, printed dimmed on the console."""

    def __init__(self, console: Console):
        self._console = console

    def write(self, text: str) -> None:
        if text.strip():
            self._console.print(f"  output {text.strip()}", style="dim", markup=False,
                                highlight=False)

    def flush(self) -> None:
        pass
