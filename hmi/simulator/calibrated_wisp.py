"""A simulated WISP calibrated the way a clinic would calibrate a real one: on the simulated
rigs (the static fixture, pendulum runs, a guided hand rotation aligned to the
accelerometer). Used by the demo, the guided sessions with ``--simulate``, training's
simulated datasets and the benchmarks."""

from __future__ import annotations

import numpy as np


def calibrate_simulated_wisp(seed: int, sensor: int, pendulum_orientations=(0, 3, 6, 9, 12, 15)):
    """Calibrate a simulated WISP the way a clinic would, on the simulated rigs (fixture,
    pendulum runs, guided hand rotation aligned to the accelerometer)."""
    from hmi.calibration.accelerometer import NineParameterCalibrator, find_poses
    from hmi.calibration.calibration_file import SensorCalibration, WispCalibration
    from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
    from hmi.calibration.magnetometer import EllipsoidCalibrator, align_to_accelerometer
    from hmi.calibration.noise import pose_noise
    from hmi.calibration.recording_csv import EncoderRecording, RawRecording
    from hmi.fusion.noise_job import chain_dict
    from hmi.simulator import rigs

    def raw(run):
        return RawRecording.from_counts("rig", run.t_s, run.counts)

    fixture = rigs.static_fixture(seed, sensor)
    poses = find_poses(raw(fixture))
    a = NineParameterCalibrator().fit(poses.mean_counts)
    acc = SensorCalibration(a.bias_counts_, a.matrix_, "m/s^2", a.model, a.residual_rms_mps2)
    runs = [rigs.pendulum_run(seed, sensor, k) for k in pendulum_orientations]
    gyro = PendulumCalibrator(acc).fit(
        [PendulumRun(raw(p), EncoderRecording("enc", p.encoder_t_s, p.encoder_angle_deg))
         for p in runs]).calibration(["simulated pendulum"])
    hand = rigs.hand_rotation(seed, sensor, feedback=True)
    el = EllipsoidCalibrator().fit(hand.counts[:, 6:9])
    up = np.array([acc.apply(fixture.counts[x:y, :3]).mean(0) for x, y in poses.intervals])
    mu = np.array([el.transform(fixture.counts[x:y, 6:9]).mean(0) for x, y in poses.intervals])
    rotation, _ = align_to_accelerometer(mu, up)
    mag = SensorCalibration(el.bias_counts_, rotation @ el.matrix_, "normalised", el.model,
                            el.residual_rms)
    cal = WispCalibration(sensor, {"accelerometer": acc, "gyroscope": gyro, "magnetometer": mag})
    # as hmi calibrate accel does
    noise = pose_noise(cal, raw(fixture), poses.intervals, "the simulated fixture")
    cal.noise, cal.fusion = noise.to_dict(), chain_dict(noise)
    return cal
