"""``hmi gait`` and ``hmi gait-history``: strides and gait events from a recording (or a
simulated walk), stored with the user's data when asked, and compared over days."""

from __future__ import annotations

import numpy as np

from hmi.app.data_home import user_paths
from hmi.errors import HmiError
from hmi.gait.events import GaitEvents, GaitSettings, detect, sagittal_axis
from hmi.gait.report import (
    STRIDE_COLUMNS,
    GaitSummary,
    history_lines,
    history_plot,
    load_sessions,
    plot,
    save_session,
    write_strides,
)

AXES = {"x": (1, 0, 0), "-x": (-1, 0, 0), "y": (0, 1, 0), "-y": (0, -1, 0), "z": (0, 0, 1),
        "-z": (0, 0, -1)}


def analyse(t_s: np.ndarray, gyro_dps: np.ndarray, site: str, right_axis: str | None
            ) -> tuple[GaitEvents, tuple[np.ndarray, np.ndarray], str]:
    """Events from a recording's gyroscope: the sagittal rate about the given axis (the
    sensor axis pointing to the walker's right), or about the walk's own principal axis."""
    ok = np.isfinite(gyro_dps).all(axis=1) & np.isfinite(t_s)
    t_s, gyro_dps = t_s[ok], gyro_dps[ok]
    if len(t_s) < 10:
        raise HmiError("the recording has fewer than 10 complete rows: nothing to analyse")
    rate = 1.0 / float(np.median(np.diff(t_s)))
    if right_axis is not None:
        axis = np.asarray(AXES[right_axis], dtype=float)
        said = f"sagittal axis: sensor {right_axis} (given)"
    else:
        axis, share = sagittal_axis(gyro_dps, rate)
        said = (f"sagittal axis: sensor ({axis[0]:+.2f}, {axis[1]:+.2f}, {axis[2]:+.2f}), "
                f"{100 * share:.0f} % of the rotation (from the walk; --right-axis to state it)")
        if share < 0.5:
            said += ": the walk has no clear main rotation axis; check the sensor's site"
    s = gyro_dps @ axis
    return detect(t_s, s, site, GaitSettings()), (t_s, s), said


def run_gait(*, t_s, gyro_dps, site: str, out: str, plot_path: str | None, user: str | None,
             right_axis: str | None, source: str, rate_note: str | None = None
             ) -> tuple[list[str], GaitEvents]:
    """``hmi gait`` on one recording's samples: the strides written to ``out``, a plot, the
    session stored with the user's data; returns the lines to print and the events."""
    events, (t_used, s_dps), said = analyse(t_s, gyro_dps, site, right_axis)
    summary = GaitSummary.of(events, site)
    lines = [said] + ([rate_note] if rate_note else [])
    if not events.strides:
        raise HmiError(f"{source}: no strides found ({len(events.swing_peak_s)} swings): a "
                       "walk of at least three strides, the sensor on a foot or shank, is "
                       "needed; check --site and the sensor's mounting")
    write_strides(out, events)
    lines.append(f"wrote {len(events.strides)} strides ({', '.join(STRIDE_COLUMNS)}) to {out}")
    if plot_path:
        lines.append(f"plot: {plot(plot_path, t_used, s_dps, events, f'{site}: {source}')}")
    if user:
        folder = user_paths(user).ensure("gait")
        lines.append(f"stored as {save_session(folder, summary, events, source)}")
    lines.append(summary.line())
    return lines, events


def run_history(*, user: str, site: str | None, plot_path: str | None) -> list[str]:
    """``hmi gait-history``: the user's stored sessions as a table (and a plot)."""
    paths = user_paths(user)
    sessions = load_sessions(paths.folder / "gait", site)
    if not sessions:
        raise HmiError(f"no gait sessions stored for user {user!r} in {paths.folder / 'gait'}: "
                       f"run hmi gait REC.csv --out STRIDES.csv --user {user}")
    lines = history_lines(sessions)
    if plot_path:
        lines.append(f"plot: {history_plot(plot_path, sessions, user)}")
    return lines


def simulated_walk(seed: int, site: str, sensor: int = 1):
    """A simulated WISP on a walking user's foot or shank, calibrated on the simulated rigs
    (all simulated): the calibrated samples and the walk's true events."""
    from scipy.spatial.transform import Rotation

    from hmi.calibration.apply import StreamCalibrator
    from hmi.io.samples import SampleBlock
    from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
    from hmi.simulator.system import VirtualWisp, wisp_errors
    from hmi.simulator.walker import WalkingUser

    rng = np.random.default_rng([seed, 77])
    mount = Rotation.from_euler("xyz", rng.uniform(-15, 15, 3), degrees=True)  # the strap
    walker = WalkingUser(rng, site=site, mount=mount)
    wisp = VirtualWisp(sensor, 0, 0, wisp_errors(seed, sensor), walker,
                       np.random.default_rng([seed, sensor, 901]), 4.1)
    t = np.arange(0.0, walker.end_s, 1 / 40.0)
    counts, _ = wisp.sample(t)
    block = SampleBlock(sensor, np.arange(len(t)), t, t.copy(), counts,
                        np.full(len(t), 4.1, np.float32), np.zeros(len(t), np.uint8))
    cal = calibrate_simulated_wisp(seed, sensor)
    calibrated = StreamCalibrator({sensor: cal}).process(block)
    return calibrated, walker
