"""The live pipeline in a thread of its own, for the workbench (``hmi ui``): the same
:func:`~hmi.app.live_session.run_live` as ``hmi run``, started and stopped from the page, with
a tap that keeps what the live view shows - the typed events with sequence numbers, each
sensor's angular rate and angles a few times a second, and the stream's health (rate, packet
loss, battery).

Pause and the emergency stop are commands taken by the live thread between batches (as the
global hotkeys' are), so the engine is only ever touched by the thread that runs it.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from rich.console import Console

from hmi.actions.events import Event, EventKind
from hmi.errors import HmiError

_KEEP_EVENTS = 500
_KEEP_SAMPLES = 600
_SAMPLE_EVERY_S = 0.1


@dataclass(frozen=True)
class RunRequest:
    """What to run: a profile (a name or a path, as ``hmi run --profile``), a source URL and an
    output backend name; ``seconds`` ends it on its own (None: until stopped)."""

    profile: str
    source: str
    output: str = "dry-run"
    seconds: float | None = None


class LiveRunner:
    """One user's live pipeline, at most one run at a time. ``backend_for(name)`` opens the
    output backend of that name (the workbench's keeps a dry run's lines for the page)."""

    def __init__(self, user: str, backend_for: Callable, clock: Callable[[], float] = time.monotonic):
        self.user = user
        self._backend_for = backend_for
        self._clock = clock
        self._lock = threading.Lock()
        self._data_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._commands: deque[str] = deque()
        self._session = None
        self._events: deque[tuple[int, dict]] = deque(maxlen=_KEEP_EVENTS)
        self._samples: deque[tuple[int, dict]] = deque(maxlen=_KEEP_SAMPLES)
        self._seq = 0
        self._last_sample_s = -math.inf
        self._monitor = None
        self._source = None
        self._battery_percent: dict[int, float] = {}
        self._sensors: list[dict] = []
        self.request: RunRequest | None = None
        self.ended: str | None = None
        """Why the last run ended (None while one runs or before the first)."""

    # control ---------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, request: RunRequest) -> None:
        """Start a run; a one-line :class:`HmiError` when one runs already or when the profile,
        the source or the output cannot be opened (nothing is left half-started)."""
        from hmi.app.live_session import resolve_profile
        from hmi.app.sources import open_source
        from hmi.feedback.stream_view import StreamMonitor
        from hmi.profiles import schema

        with self._lock:
            if self.running:
                raise HmiError("the live pipeline runs already: stop it first")
            path = resolve_profile(request.profile, self.user)
            schema.load(path)
            backend = self._backend_for(request.output)
            try:
                source = open_source(request.source)
            except BaseException:
                backend.close()  # nothing left half-started
                raise
            self._stop = threading.Event()
            self._commands.clear()
            self._monitor = StreamMonitor()
            self._battery_percent, self._sensors = {}, []
            self._source, self._session, self.request, self.ended = source, None, request, None
            self._thread = threading.Thread(target=self._run, args=(path, source, backend, request),
                                            name="wisp-hmi live", daemon=True)
            self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the run (everything held is released on the way out); nothing when none runs."""
        thread = self._thread
        if thread is None:
            return
        self._stop.set()
        thread.join(timeout_s)

    def pause(self) -> bool:
        """Pause the running pipeline (as the pause hotkey does, but never resumes). False when
        nothing runs."""
        if not self.running:
            return False
        self._commands.append("pause")
        return True

    def resume(self) -> bool:
        if not self.running:
            return False
        self._commands.append("resume")
        return True

    def emergency_stop(self) -> bool:
        """Release everything and stop. False when nothing runs."""
        if not self.running:
            return False
        self._commands.append("stop")
        return True

    # what the page reads ---------------------------------------------------------------------
    def status(self) -> dict:
        """Running or not, the mode, what is held, each sensor's health."""
        out = {"running": self.running, "ended": self.ended,
               "request": None if self.request is None else vars(self.request)}
        session = self._session
        if session is not None and self.running:
            built = session.built
            engine = built.pipeline.engine
            out.update(mode=str(engine.mode.value), waiting_for_neutral=engine.waiting_for_neutral,
                       held=[f"{k} {n}" for k, n in built.output.held],
                       profile=session.profile_path)
            out["sensors"] = self._sensors  # made by the live thread, which owns the counters
        return out

    def since(self, seq: int) -> tuple[int, list[dict], list[dict]]:
        """Events and samples newer than ``seq``: (latest seq, events, samples)."""
        with self._data_lock:
            events = [e for s, e in self._events if s > seq]
            samples = [x for s, x in self._samples if s > seq]
            return self._seq, events, samples

    # the live thread -------------------------------------------------------------------------
    def _keep(self, into: deque, item: dict) -> None:
        with self._data_lock:
            self._seq += 1
            into.append((self._seq, item))

    def _event(self, event: Event) -> None:
        self._keep(self._events, event.to_json())

    def _run(self, path: str, source, backend, request: RunRequest) -> None:
        from hmi.app.live_session import run_live
        from hmi.feedback.events import EventStream

        events = EventStream([self._event])
        ended = "ended: the source finished"
        try:
            run_live(profile_path=path, source=source, backend=backend, user=self.user,
                     console=Console(quiet=True), events=events, seconds=request.seconds,
                     simulated_seed=1 if request.source.startswith("sim:") else None,
                     hotkeys=False, view=False, stop=self._stop, sinks=[self._tap],
                     on_session=self._attach, keep_simulated=False)
            if self._stop.is_set():
                ended = "stopped"
        except HmiError as exc:
            ended = f"stopped: {exc}"
        except Exception as exc:  # noqa: BLE001 - said on the page; the session released on its way out
            ended = f"stopped by a fault: {type(exc).__name__}: {exc}"
        finally:
            self.ended = ended
            self._event(Event(EventKind.STATUS, 0.0, what="live pipeline", why=ended))

    def _attach(self, session) -> None:
        self._session = session

    def _tap(self, batch, now_s: float) -> None:
        """After each batch went through the pipeline: commands, the health monitor, and a
        sample of each sensor's rates and angles every ``_SAMPLE_EVERY_S``."""
        session = self._session
        if session is None:
            return
        engine = session.built.pipeline.engine
        while self._commands:
            command = self._commands.popleft()
            if command == "pause" and str(engine.mode.value) != "paused":
                engine.pause(engine.now_s, "paused from the workbench")
            elif command == "resume" and str(engine.mode.value) == "paused" and not engine.stopped:
                engine.resume(engine.now_s, "resumed from the workbench")
            elif command == "stop":
                engine.emergency_stop(engine.now_s, "emergency stop (workbench)")
                self._stop.set()
        self._monitor.update(batch, now_s)
        for block in batch.blocks:  # a controller or phone says its charge in percent
            if block.battery_percent is not None and len(block) and not math.isnan(block.battery_percent[-1]):
                self._battery_percent[block.sensor_id] = round(float(block.battery_percent[-1]))
        if now_s - self._last_sample_s < _SAMPLE_EVERY_S:
            return
        self._last_sample_s = now_s
        self._sensors = [{"id": r.sensor_id, "rate_hz": round(r.rate_hz, 1), "loss_pct": round(r.loss_pct, 2),
                          "battery_v": None if math.isnan(r.battery_v) else round(r.battery_v, 2),
                          "battery_percent": self._battery_percent.get(r.sensor_id),
                          "silent_s": round(r.silent_s, 2)}
                         for r in self._monitor.rows(self._source.counters, self._clock())]
        for sid, block in list(session.built.pipeline.latest_angles.items()):
            if not len(block.t_s):
                continue
            self._keep(self._samples, {
                "sensor": sid, "t_s": round(float(block.t_s[-1]), 3),
                "rates_dps": [round(float(v), 2) for v in block.rates_dps[-1]],
                "angles_deg": [round(float(v), 2) for v in block.angles_deg[-1]],
                "angle_names": list(block.site.angle_names)})
