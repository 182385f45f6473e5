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
                  byte_error_rate: float = 0.0) -> EventStream:
    """The live pipeline on the embedded default: a simulated user on a simulated base
    station (pseudo-terminal, the real reader), the bundled model, the default profile."""
    from hmi.output.choose import open_output
    from hmi.output.dry_run import DryRunOutput

    events = EventStream([lambda e: console.print(describe(e), markup=False, highlight=False)
                          if e.kind != "status" else None])
    actions = open(actions_path, "w", encoding="utf-8") if actions_path else None
    try:  # dry-run: on the console without the moves; to --actions with them
        backend = DryRunOutput(actions or _Echo(console), moves=actions is not None) \
            if output_name == "dry-run" else open_output(output_name)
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
