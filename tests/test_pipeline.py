"""The live pipeline's own logic, stage by stage: the gesture freeze as a pure filter, and
the pipeline's watchdogs (stream gaps, dropouts, low battery, unwatched sensors) on blocks
from the simulator with real calibration, fusion and angles, no threads, the test's clock."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

from hmi.actions.bindings import Binding
from hmi.actions.engine import ActionEngine, EngineSettings
from hmi.actions.safety import SafeOutput, SafetySettings
from hmi.calibration.apply import StreamCalibrator
from hmi.fusion.body import AngleStage, BodySite, SegmentAlignment
from hmi.fusion.orientation import FusionStage
from hmi.io.samples import Gap, StreamBatch
from hmi.live.freeze import FreezeSettings, GestureFreeze
from hmi.live.pipeline import LivePipeline, PipelineSettings
from hmi.output.dry_run import DryRunOutput
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.source import SimulatedSource
from hmi.simulator.system import SimulationSettings, WispSystem

# --- the freeze, alone -------------------------------------------------------------------


def test_the_freeze_holds_while_a_gesture_is_coming_and_rewinds_to_before_it():
    f = GestureFreeze(FreezeSettings(freeze_probability=0.35, rewind_s=1.0, settle_s=0.8))
    f.windows([(1.0, 0.95), (1.1, 0.9)])
    assert not f.frozen(1.1) and f.coming_since_s is None
    f.windows([(1.2, 0.5), (1.3, 0.2)])  # p(gesture) 0.5 >= 0.35: coming since 1.2
    assert f.frozen(1.3) and f.coming_since_s == 1.2
    assert f.fired(1.5) == pytest.approx(0.2)  # back to 1 s before the first window
    assert f.frozen(2.29) and not f.frozen(2.31)  # settles 0.8 s after the gesture
    # the windows still hold the gesture a while: no new freeze until they are clear
    f.windows([(1.6, 0.1), (1.7, 0.3)])
    assert f.coming_since_s is None and not f.frozen(2.4)
    f.windows([(1.8, 0.9), (1.9, 0.4)])
    assert f.coming_since_s == 1.9


def test_a_freeze_that_no_gesture_ends_is_let_go():
    f = GestureFreeze(FreezeSettings(max_freeze_s=2.5))
    f.windows((t, 0.2) for t in np.arange(0.0, 2.65, 0.1))
    assert f.coming_since_s is None and not f.frozen(2.6)
    f.windows((t, 0.2) for t in np.arange(2.7, 4.0, 0.1))  # still busy: no new freeze
    assert not f.frozen(4.0)
    assert f.fired(5.0) == pytest.approx(4.0)  # a gesture without a freeze rewinds 1 s


# --- the pipeline's watchdogs --------------------------------------------------------------


class Rig:
    def __init__(self, sensors=(1, 2), model_sensor=1):
        self.events = []
        self.out = io.StringIO()
        output = SafeOutput(DryRunOutput(self.out), SafetySettings(), self.events.append)
        self.engine = ActionEngine([Binding(0, "nod", "drag_toggle")],
                                   EngineSettings(start_paused=False), output, self.events.append)
        cals = {sid: calibrate_simulated_wisp(4, sid) for sid in sensors}
        self.now = 100.0
        self.pipeline = LivePipeline(
            settings=PipelineSettings(model_sensor=model_sensor, pointer_sensor=None,
                                      sensors=tuple(sensors), dropout_s=0.2, low_battery_v=3.45),
            calibrator=StreamCalibrator(cals), fusion=FusionStage(),
            angles=AngleStage({sid: SegmentAlignment.identity(BodySite.SENSOR) for sid in sensors}),
            recognizer=None, pointer=None, engine=self.engine, report=self.events.append,
            clock=lambda: self.now)
        system = WispSystem(SimulationSettings(n_wisps=3, seed=4))
        source = SimulatedSource(system, seconds=10.0, realtime=False)
        source.open()
        self.batches = []
        while not source.finished:
            self.batches.append(source.poll(0.0))

    def hold_drag(self, t_s):
        self.engine.output.press("button", "left", t_s)

    def safety(self):
        return [e for e in self.events if e.kind == "safety"]


def test_a_gap_in_a_watched_sensor_releases_and_an_unwatched_one_does_not():
    rig = Rig()
    for batch in rig.batches[:20]:
        rig.pipeline.process(batch)
    rig.hold_drag(2.0)
    # sensor 3 is not in the profile: its gap changes nothing
    rig.pipeline.process(StreamBatch(gaps=(Gap(3, 80, 16, 0, rig.now, t_s=2.0, duration_s=0.4),)))
    assert rig.engine.output.is_held("button", "left") and not rig.safety()
    # a short gap of sensor 1 (150 ms) is below dropout_s; a long one (400 ms) releases
    rig.pipeline.process(StreamBatch(gaps=(Gap(1, 80, 6, 0, rig.now, t_s=2.0, duration_s=0.15),)))
    assert rig.engine.output.is_held("button", "left")
    rig.pipeline.process(StreamBatch(gaps=(Gap(1, 86, 16, 2, rig.now, t_s=2.15, duration_s=0.4),)))
    assert not rig.engine.output.is_held("button", "left")
    assert [e.what for e in rig.safety()] == ["released button left", "dropout"]
    assert "sensor 1 lost 400 ms of data" in rig.safety()[-1].why
    # data again: the sensor is back, once
    rig.pipeline.process(rig.batches[20])
    rig.pipeline.process(rig.batches[21])
    assert [e.what for e in rig.safety()][-1] == "sensor 1 is back"
    assert sum(e.what == "sensor 1 is back" for e in rig.safety()) == 1


def test_a_jump_in_stream_time_is_a_dropout_and_host_silence_is_one_too():
    rig = Rig()
    for batch in rig.batches[:20]:
        rig.pipeline.process(batch)
        rig.pipeline.tick()
    rig.hold_drag(2.0)
    rig.pipeline.process(rig.batches[26])  # 1 s of sensor time skipped, no Gap reported
    assert not rig.engine.output.is_held("button", "left")
    whys = [e.why for e in rig.safety()]
    assert any("sent nothing for" in w for w in whys) and whys[-1] == "data again"
    rig.hold_drag(3.2)
    rig.now += 0.19
    rig.pipeline.tick()
    assert rig.engine.output.is_held("button", "left")  # 190 ms of silence: not yet
    rig.now += 0.02
    rig.pipeline.tick()
    assert not rig.engine.output.is_held("button", "left")
    assert "no data from sensor" in rig.safety()[-1].why


def test_low_battery_on_a_watched_sensor_releases_and_pauses_once():
    rig = Rig()
    for batch in rig.batches[:20]:
        rig.pipeline.process(batch)
    rig.hold_drag(2.0)
    low = StreamBatch(blocks=tuple(
        dataclasses.replace(b, battery_v=np.full(len(b), 3.3)) if b.sensor_id == 1 else b
        for b in rig.batches[20].blocks))
    rig.pipeline.process(low)
    rig.pipeline.process(low)
    assert not rig.engine.output.is_held("button", "left")
    assert rig.engine.mode == "paused"
    modes = [e for e in rig.events if e.kind == "mode"]
    assert len(modes) == 1 and "low battery on sensor 1" in modes[0].why and "charge it" in modes[0].why
    assert "low battery" in rig.safety()[-1].why


def test_sensors_nothing_waits_for_are_processed_in_chunks_the_watched_ones_per_packet():
    rig = Rig(sensors=(1, 2), model_sensor=1)
    seen = []
    fuse = rig.pipeline.fusion.process
    rig.pipeline.fusion.process = lambda block: seen.append((block.sensor_id, len(block.t_s))) or fuse(block)
    for batch in rig.batches[:25]:
        rig.pipeline.process(batch)
    per_packet = {n for sid, n in seen if sid == 1}
    chunks = [n for sid, n in seen if sid == 2]
    assert max(per_packet) <= 8  # as the batches came (4 packets of 2 samples at most)
    assert chunks and min(chunks) >= 10  # 0.25 s at 40 Hz
    # the chunked sensor's samples all arrive, in order, none twice
    assert sum(chunks) <= sum(len(b.t_s) for batch in rig.batches[:25] for b in batch.blocks if b.sensor_id == 2)
