"""Heading drift without a magnetometer: 10 minutes of simulated head use, four conditions.

    .venv/bin/python benchmarks/bench_heading_drift.py [--minutes 10] [--seeds 3]

Simulated throughout: a WISP (documented noise and bias walk, 40 Hz) calibrated on the
simulated rigs, on a head that moves and holds (``activity_session``) for the whole time, in
four conditions: plain; with a 0.3 deg tremor (4-8 Hz); with slow deliberate turns of
1-2 deg/s (10-30 s each, about once a minute); both. The samples go through the live chain
(the calibration stage with its bias tracker, then the causal filter) without the
magnetometer, with the settings the chain takes from the WISP's measured noise (20 s of
rest). Heading drift is the heading error at the end
against the error over 10-20 s (the earth frames are aligned there), in degrees per 10
minutes, mean and worst over seeds. Then the same with the gyroscope's bias walk set to the
upper bound measured on the real BROAD trials' still starts (Allan deviation 0.002 deg/s at
10 s: K <= 0.0011 deg/s/sqrt(s)), to show where the limit comes from.
Target (issue 14): under 2 deg per 10 minutes in every condition.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.calibration.apply import StreamCalibrator
from hmi.calibration.bias_tracker import BiasTrackerSettings
from hmi.calibration.noise import white_noise
from hmi.fusion.noise_settings import from_noise
from hmi.fusion.orientation import FusionSettings, OrientationEstimator
from hmi.io.samples import SampleBlock
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.motion import Rest, SlowTurns, Tremor, activity_session
from hmi.simulator.system import VirtualWisp, wisp_errors

RATE = 40.0
SENSOR = 3
CONDITIONS = ("plain", "tremor", "slow turns", "tremor + slow turns")
REAL_WALK = 0.0011
def motion(condition: str, rng, seconds):
    script = activity_session(rng, seconds, reach_deg=(40.0, 25.0, 15.0), hold_s=(1.0, 6.0))
    if "tremor" in condition:
        script = Tremor(script, rng, 0.3)
    if "turns" in condition:
        script = SlowTurns(script, rng, seconds)
    return script


def errors(seed: int, walk: float | None):
    e = wisp_errors(seed, SENSOR)
    if walk is None:
        return e
    chip = dataclasses.replace(e.gyro.chip, bias_walk_units_per_sqrt_s=walk)
    return dataclasses.replace(e, gyro=dataclasses.replace(e.gyro, chip=chip))


def samples(seed, script, seconds, walk, stream):
    wisp = VirtualWisp(SENSOR, 0, 0, errors(seed, walk), script,
                       np.random.default_rng([seed, SENSOR, stream]), 4.1)
    t = np.arange(int(seconds * RATE)) / RATE
    counts, truth = wisp.sample(t)
    return SampleBlock(SENSOR, np.arange(len(t)), t, t.copy(), counts,
                       np.full(len(t), 4.1, np.float32), np.zeros(len(t), np.uint8)), truth


def measured_chain(seed: int, cal, walk):
    """The settings the chain takes from this WISP's noise, measured on 20 s of rest."""
    block, _ = samples(seed, Rest(), 20.0, walk, 903)
    cb = StreamCalibrator({SENSOR: cal}).process(block)
    noise, _ = white_noise(block.t_s, cb.gyro_dps, cb.acc_mps2, source="20 s of rest")
    if walk is not None:  # as a long still recording's Allan deviation would give it
        noise = dataclasses.replace(noise, gyro_rate_walk_dps_per_sqrt_s=walk)
    return from_noise(noise)


def heading_drift(seed: int, condition: str, seconds: float, cal, fusion: FusionSettings,
                  tracker: BiasTrackerSettings, walk: float | None) -> float:
    script = motion(condition, np.random.default_rng([seed, 31]), seconds)
    block, truth = samples(seed, script, seconds, walk, 902)
    cb = StreamCalibrator({SENSOR: cal}, tracker).process(block)
    est = OrientationEstimator(dataclasses.replace(fusion, use_magnetometer=False))
    out = est.update(dataclasses.replace(cb, mag_norm=None))
    e = Rotation.from_quat(out.q_wxyz[:, [1, 2, 3, 0]])
    tr = Rotation.from_quat(truth.q_wxyz[:, [1, 2, 3, 0]])
    err = tr * e.inv()  # earth-frame error; its heading is the part about the vertical
    heading = np.degrees(np.unwrap(err.as_euler("ZYX")[:, 0]))
    t = block.t_s
    start = heading[(t >= 10.0) & (t < 20.0)].mean()
    end = heading[t >= t[-1] - 5.0].mean()
    return float((end - start) * 600.0 / (seconds - 15.0))


def table(seeds: int, seconds: float, walk: float | None) -> None:
    cals = {s: calibrate_simulated_wisp(s, SENSOR) for s in range(1, seeds + 1)}
    chains = {s: measured_chain(s, cals[s], walk) for s in cals}
    print(f"  {chains[1].describe()}")
    for condition in CONDITIONS:
        drifts = np.abs([heading_drift(s, condition, seconds, cals[s], chains[s].fusion,
                                       chains[s].tracker, walk) for s in cals])
        print(f"  {condition:20s} {drifts.mean():6.2f} deg per 10 min (worst {drifts.max():5.2f}; "
              f"seeds {', '.join(f'{d:.2f}' for d in drifts)})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    seconds = 60.0 * args.minutes
    print(f"heading drift, deg per 10 min, {args.seeds} seeds x {args.minutes:g} min of head use "
          "without the magnetometer (simulated)")
    print("the simulated WISP (gyroscope bias walk 0.02 deg/s/sqrt(s)):")
    table(args.seeds, seconds, None)
    k = 0.02
    print(f"  the limit: a bias walking at K is unobservable while the head turns without rest;"
          f" over T s its heading error has sd K T^1.5 / sqrt(3): {k * 20 ** 1.5 / 3 ** 0.5:.1f} "
          f"deg for a 20-s slow turn, {k * 30 ** 1.5 / 3 ** 0.5:.1f} deg for 30 s")
    print(f"the same WISP with the bias walk of the real BROAD sensor (K = {REAL_WALK}):")
    table(args.seeds, seconds, REAL_WALK)


if __name__ == "__main__":
    main()
