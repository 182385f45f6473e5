"""Stage contracts: blocks check their shapes, carry their channels and rate; any sensor's
integer counts, 6 or 9 axes, at its own rate, go through calibration and fusion; gaps are in
seconds on the blocks' time base, live and from a log."""

from __future__ import annotations

import numpy as np
import pytest

from hmi.calibration.apply import CalibratedBlock, StreamCalibrator
from hmi.calibration.calibration_file import SensorCalibration, WispCalibration
from hmi.cli import main
from hmi.fusion import quaternion
from hmi.fusion.orientation import FusionStage
from hmi.io.recording import LogWriter, read_log
from hmi.io.samples import SIX_AXES, SampleBlock
from hmi.simulator.source import SimulatedSource
from hmi.simulator.system import SimulationSettings, WispSystem


def _block(n=4, counts=None, **kw):
    t = np.arange(n) / 100.0
    counts = np.zeros((n, 6), np.int16) if counts is None else counts
    return SampleBlock(7, np.arange(n), t, t.copy(), counts, np.full(n, 4.0, np.float32),
                       np.zeros(n, np.uint8), **{"channels": SIX_AXES, "rate_hz": 100.0, **kw})


def test_blocks_refuse_what_their_contract_does_not_allow():
    assert _block().mag_counts is None and not _block().has_magnetometer
    with pytest.raises(ValueError, match="counts must have shape"):
        _block(counts=np.zeros((4, 9), np.int16))
    with pytest.raises(ValueError, match="integer counts"):
        _block(counts=np.zeros((4, 6)))
    with pytest.raises(ValueError, match="rate_hz must be 25-1000"):
        _block(rate_hz=5.0)
    with pytest.raises(ValueError, match="channels must be"):
        _block(channels=("a", "b", "c", "d", "e", "f"))
    t = np.arange(3) / 40.0
    with pytest.raises(ValueError, match="gyro_dps must have shape"):
        CalibratedBlock(1, t, t, np.zeros((3, 3)), np.zeros((2, 3)), None)


def test_a_six_axis_signed_sensor_at_100_hz_turns_as_it_should():
    """2 s still, then 30 deg/s about Z for 6 s, as signed 16-bit counts (1000 per unit) with
    no magnetometer: the fused heading turns 30 degrees in every second of the turn. At a
    wrongly assumed 40 Hz it would turn 75."""
    n_rest, n_turn = 200, 600
    rng = np.random.default_rng(3)
    gyro = np.zeros((n_rest + n_turn, 3))
    gyro[n_rest:, 2] = 30.0
    acc = np.tile([0.0, 0.0, 9.81], (n_rest + n_turn, 1))
    counts = np.rint(np.hstack([acc, gyro]) * 1000 + rng.normal(0, 2, (n_rest + n_turn, 6))).astype(np.int16)
    unit = SensorCalibration(np.zeros(3), np.eye(3) / 1000.0, "", "test", 0.0)
    cal = WispCalibration(7, {"accelerometer": unit, "gyroscope": unit})
    calibrate, fuse = StreamCalibrator({7: cal}), FusionStage()
    q = []
    for a in range(0, n_rest + n_turn, 2):  # live-sized blocks, 100 Hz on the sensor's clock
        index = np.arange(a, a + 2)
        block = SampleBlock(7, index, index / 100.0, np.zeros(2), counts[a:a + 2],
                            np.full(2, 4.0, np.float32), np.zeros(2, np.uint8), channels=SIX_AXES,
                            rate_hz=100.0)
        c = calibrate.process(block)
        assert c.mag_norm is None and c.rate_hz == 100.0
        out = fuse.process(c)
        assert out.rate_hz == 100.0
        q.append(out.q_wxyz)
    q = np.vstack(q)
    second = [quaternion.multiply(quaternion.conjugate(q[i]), q[i + 100]) for i in range(300, 700, 100)]
    turned = [np.degrees(2 * np.arccos(min(1.0, abs(s[0])))) for s in second]
    np.testing.assert_allclose(turned, 30.0, atol=1.0)


def test_gaps_are_in_seconds_on_the_blocks_time_base_live_and_from_a_log(tmp_path):
    system = WispSystem(SimulationSettings(n_wisps=2, seed=5, packet_loss=0.2))
    source = SimulatedSource(system, seconds=6.0, realtime=False)
    source.open()
    log = tmp_path / "g.wlog"
    writer = LogWriter(str(log), source="sim")
    gaps, blocks = [], []
    while not source.finished:
        batch = source.poll(0.0)
        writer.write(batch, 0.0, source.counters)
        gaps += batch.gaps
        blocks += batch.blocks
    writer.close(source.counters, 0.0)
    assert len(gaps) > 20

    def check(gaps, blocks):
        times = {sid: np.concatenate([b.t_s for b in blocks if b.sensor_id == sid]) for sid in (1, 2)}
        for gap in gaps:  # the sample before the gap is there, none inside it, the next after it
            t = times[gap.sensor_id]
            assert gap.duration_s == pytest.approx(gap.n_samples / 40.0)
            assert np.isclose(t, gap.t_s - 1 / 40.0).any()
            assert not ((t > gap.t_s - 1e-6) & (t < gap.t_s + gap.duration_s - 1e-6)).any()
            assert np.isclose(t, gap.t_s + gap.duration_s).any()

    check(gaps, blocks)
    back = read_log(str(log))
    assert [(g.sensor_id, g.t_s, g.duration_s) for g in back.gaps] == \
        [(g.sensor_id, g.t_s, g.duration_s) for g in gaps]
    check(back.gaps, back.blocks)


def test_fuse_refuses_a_rate_the_timestamps_disagree_with(tmp_path, capsys):
    path = tmp_path / "c.csv"
    t = np.arange(200) / 40.0
    rows = ["t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_dps,gyro_y_dps,gyro_z_dps"]
    rows += [f"{x:.4f},0,0,9.81,0,0,0" for x in t]
    path.write_text("\n".join(rows) + "\n")
    assert main(["fuse", str(path), "--out", str(tmp_path / "o.csv"), "--rate", "400"]) == 2
    assert "disagrees with the file's sample times (40.0 Hz)" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()
    with pytest.raises(SystemExit):
        main(["fuse", str(path), "--out", str(tmp_path / "o.csv"), "--rate", "-50"])
    assert "sample rate from 25 to 1000 Hz" in capsys.readouterr().err
    assert main(["fuse", str(path), "--out", str(tmp_path / "o.csv"), "--rate", "40"]) == 0
