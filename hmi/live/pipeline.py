"""The live pipeline, one synchronous tick per batch of samples:

    samples -> calibration -> fusion -> angles -> recogniser -> action engine -> safe output
                                            \\-> pointer ------------------/

Built by the composition root (hmi/app/live_session.py) with every stage passed in; the only
concurrency is the reader's worker at the input edge. Within a block, pointer samples and
gesture events are taken in stream-time order, so a replay of a recording gives exactly
the actions the live run gave. Watchdogs: a sensor that the profile uses sends nothing for
``dropout_s`` (host time, :meth:`tick`) or its stream has a gap that long (stream time):
everything held is released. A battery below ``low_battery_v`` (or, for a device that reports a level,
``low_battery_percent``): released and paused.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hmi.actions.engine import ActionEngine
from hmi.actions.events import Event, EventKind
from hmi.actions.pointer import PointerControl
from hmi.calibration.apply import CALIBRATED_COLUMNS, StreamCalibrator
from hmi.fusion.body import AngleStage
from hmi.fusion.orientation import FusionStage
from hmi.io.recording import join_blocks
from hmi.io.samples import StreamBatch
from hmi.live.freeze import FreezeSettings, GestureFreeze
from hmi.profiles.sections import POINTER, SAFETY
from hmi.recognition.recognizer import StreamRecognizer

RECOGNISER_CHANNELS = [*CALIBRATED_COLUMNS["accelerometer"], *CALIBRATED_COLUMNS["gyroscope"]]


@dataclass(frozen=True)
class PipelineSettings:
    """Which sensor feeds the recogniser and which the pointer, the sensors to watch for dropout,
    the dropout time, the low-battery voltage, and whether the pointer freezes while a gesture
    is coming."""

    model_sensor: int
    pointer_sensor: int | None
    sensors: tuple[int, ...]
    dropout_s: float = SAFETY.dropout_release_ms / 1000.0
    low_battery_v: float = SAFETY.low_battery_v
    low_battery_percent: float = SAFETY.low_battery_percent
    freeze_during_gestures: bool = POINTER.freeze_during_gestures
    freeze: FreezeSettings = FreezeSettings()
    background_s: float = 0.25
    """Sensors that neither the recogniser nor the pointer read are calibrated, fused and
    angled in chunks this long (their watchdogs still run on every packet): nothing waits
    for them, and a chunk costs what one packet costs."""


class LivePipeline:
    """One live tick: calibrate, fuse and angle each sensor's block, recognise gestures on the
    model's sensor, move the pointer, act through the engine; releases everything on sensor
    dropout or low battery. No threads, no clock of its own: everything runs on stream time."""

    def __init__(self, *, settings: PipelineSettings, calibrator: StreamCalibrator,
                 fusion: FusionStage, angles: AngleStage, recognizer: StreamRecognizer | None,
                 pointer: PointerControl | None, engine: ActionEngine,
                 report: Callable[[Event], None], mark: Callable[[float], None] = lambda _h: None,
                 clock: Callable[[], float] = time.monotonic):
        self.settings = settings
        self.calibrator, self.fusion, self.angles = calibrator, fusion, angles
        self.recognizer, self.pointer, self.engine = recognizer, pointer, engine
        self._report, self._mark, self._clock = report, mark, clock
        self._last_host: dict[int, float] = {}
        self._last_t: dict[int, float] = {}
        self._dropped_out: set[int] = set()
        self._low_battery = False
        self.freeze = GestureFreeze(settings.freeze)
        s = settings
        self.watched: frozenset[int] = frozenset(
            {s.model_sensor} | ({s.pointer_sensor} if s.pointer_sensor is not None else set()))
        """The sensors actions depend on: processed packet by packet, watched for dropouts."""
        self._background: dict[int, list] = {}
        self.latest_angles: dict[int, object] = {}
        """Each sensor's latest :class:`~hmi.fusion.body.AngleBlock`, for a live view to read."""

    def process(self, batch: StreamBatch) -> None:
        for gap in batch.gaps:
            if gap.sensor_id in self.watched and gap.duration_s >= self.settings.dropout_s:
                self._dropout(gap.sensor_id, f"sensor {gap.sensor_id} lost "
                              f"{gap.duration_s * 1000:.0f} ms of data")
        for block in batch.blocks:
            sid = block.sensor_id
            if sid not in self.settings.sensors or not len(block):
                continue
            self._mark(float(block.host_t_s[-1]))
            self._last_host[sid] = self._clock()
            last = self._last_t.get(sid)
            if last is not None and sid in self.watched and \
                    block.t_s[0] - last >= self.settings.dropout_s:
                self._dropout(sid, f"sensor {sid} sent nothing for "
                              f"{(block.t_s[0] - last) * 1000:.0f} ms")
            self._last_t[sid] = float(block.t_s[-1])
            if sid in self._dropped_out:
                self._dropped_out.discard(sid)
                self._report(Event(EventKind.SAFETY, float(block.t_s[0]),
                                   what=f"sensor {sid} is back", why="data again"))
            self._battery(block)
            if sid in self.watched:
                self._block(block)
            else:
                self._later(block)
        self._mark(float("nan"))

    def _later(self, block) -> None:
        waiting = self._background.setdefault(block.sensor_id, [])
        waiting.append(block)
        if block.t_s[-1] - waiting[0].t_s[0] >= self.settings.background_s:
            self._background.pop(block.sensor_id)
            self._block(join_blocks(waiting, block.sensor_id) if len(waiting) > 1 else block)

    def _battery(self, block) -> None:
        if self._low_battery or block.sensor_id not in self.watched:
            return
        if block.battery_percent is not None:  # a device that reports a level (NaN: on power)
            below = block.battery_percent < self.settings.low_battery_percent
            level = f"{float(np.nanmin(block.battery_percent[below])):.0f} %" if below.any() else ""
        else:
            below = block.battery_v < self.settings.low_battery_v
            level = f"{float(np.min(block.battery_v)):.2f} V"
        if below.any():
            self._low_battery = True
            t = float(block.t_s[int(np.argmax(below))])
            # released first, so that the event stream gives the reason (not just "paused")
            self.engine.release_all(f"low battery on sensor {block.sensor_id}", t)
            self.engine.pause(t, f"low battery on sensor {block.sensor_id} ({level}): charge it")

    def _block(self, block) -> None:
        cal = self.calibrator.process(block)
        if cal is None:
            return
        fused = self.fusion.process(cal)
        angles = self.angles.process(fused)
        sid, s = block.sensor_id, self.settings
        if angles is not None:
            self.latest_angles[sid] = angles
        events = []
        if sid == s.model_sensor and self.recognizer is not None:
            events = self.recognizer.process(cal.t_s, np.hstack([cal.acc_mps2, cal.gyro_dps]))
            self.freeze.windows(self.recognizer.rest_probabilities)
        if angles is not None and self.engine.waiting_for_neutral:
            self.engine.neutral_captured(float(angles.t_s[0]))
        if sid == s.pointer_sensor and angles is not None and self.pointer is not None:
            self._pointer(angles, events)
        else:
            for event in events:
                self._event(event)
            self.engine.advance(float(block.t_s[-1]))

    def _set_frozen(self, t_s: float) -> None:
        if self.pointer is not None and self.settings.freeze_during_gestures:
            self.pointer.frozen = self.freeze.frozen(t_s)

    def _pointer(self, angles, events) -> None:
        pending = sorted(events, key=lambda e: e.t_s)
        output = self.engine.output
        for t, rate, angle in zip(angles.t_s, angles.rates_dps, angles.angles_deg):
            while pending and pending[0].t_s <= t:
                self._event(pending.pop(0))
            self.engine.advance(float(t))
            self._set_frozen(float(t))
            dx, dy, dwell = self.pointer.update(float(t), rate, angle, self.engine.pointer_active)
            output.move(dx, dy, float(t))
            if dwell:
                self.engine.dwell_click(float(t))
        for event in pending:
            self._event(event)

    def _event(self, event) -> None:
        if self.pointer is not None and self.settings.freeze_during_gestures:
            dx, dy = self.pointer.rewind_to(self.freeze.fired(event.t_s))
            self.engine.output.move(dx, dy, event.t_s)
        self.engine.handle(event)

    def _dropout(self, sid: int, why: str) -> None:
        if sid in self._dropped_out:
            return
        self._dropped_out.add(sid)
        self.engine.release_all(f"dropout: {why}", self.engine.now_s)
        self._report(Event(EventKind.SAFETY, self.engine.now_s, what="dropout", why=why))

    def tick(self) -> None:
        """Host-time watchdog, called whenever the loop wakes (with or without data)."""
        now = self._clock()
        for sid in self.watched:
            last = self._last_host.get(sid)
            if last is not None and now - last >= self.settings.dropout_s:
                self._dropout(sid, f"no data from sensor {sid} for {(now - last) * 1000:.0f} ms")
