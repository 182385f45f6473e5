"""What a gait analysis writes: the strides table, a summary, a plot, and a user's sessions
over days (``users/<name>/gait/``), compared in a table and a plot."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hmi.errors import HmiError
from hmi.files import atomic_write
from hmi.gait.events import GaitEvents
from hmi.io.figures import pyplot, save

STRIDE_COLUMNS = ("ic_s", "tc_s", "stride_time_s", "stance_time_s", "swing_time_s")
SESSION_FORMAT = "wisp-hmi gait session"


@dataclass(frozen=True)
class GaitSummary:
    """The figures a therapist reads off a walk."""

    site: str
    strides: int
    cadence_steps_per_min: float
    stride_time_s: float
    stride_time_sd_s: float
    stance_percent: float
    swing_percent: float

    @classmethod
    def of(cls, events: GaitEvents, site: str) -> "GaitSummary":
        st = np.array([s.stride_time_s for s in events.strides])
        stance = np.array([s.stance_time_s for s in events.strides])
        if not len(st):
            nan = float("nan")
            return cls(site, 0, nan, nan, nan, nan, nan)
        share = 100.0 * float(np.mean(stance / st))
        return cls(site, len(st), 120.0 / float(st.mean()), float(st.mean()),
                   float(st.std(ddof=1)) if len(st) > 1 else 0.0, share, 100.0 - share)

    def line(self) -> str:
        if not self.strides:
            return f"{self.site}: no strides found"
        return (f"{self.site}: {self.strides} strides, cadence {self.cadence_steps_per_min:.1f} "
                f"steps/min, stride time {self.stride_time_s:.3f} +- {self.stride_time_sd_s:.3f} s, "
                f"stance {self.stance_percent:.1f} % / swing {self.swing_percent:.1f} %")


def stride_lines(events: GaitEvents):
    """The strides table, a line at a time (STRIDE_COLUMNS)."""
    yield ",".join(STRIDE_COLUMNS) + "\n"
    for s in events.strides:
        yield (f"{s.ic_s:.4f},{s.tc_s:.4f},{s.stride_time_s:.4f},{s.stance_time_s:.4f},"
               f"{s.swing_time_s:.4f}\n")


def write_strides(path: str, events: GaitEvents) -> None:
    """The strides table, written atomically."""
    atomic_write(path, stride_lines(events))


def plot(path: str, t_s: np.ndarray, s_dps: np.ndarray, events: GaitEvents, title: str) -> str:
    """The sagittal rate with the events marked."""
    fig, ax = pyplot().subplots(figsize=(12, 4))
    ax.plot(t_s, s_dps, lw=0.8, color="0.3", label="sagittal rate (swing +)")
    for name, times, marker, color in (("initial contact", events.ic_s, "v", "tab:blue"),
                                       ("terminal contact", events.tc_s, "^", "tab:red")):
        times = times[np.isfinite(times)]
        ax.plot(times, np.interp(times, t_s, s_dps), marker, color=color, ls="", label=name)
    ax.set(xlabel="s", ylabel="deg/s", title=title)
    ax.legend(loc="upper right")
    return save(fig, path)


def save_session(folder: Path, summary: GaitSummary, events: GaitEvents, source: str) -> Path:
    """``gait-SITE-STAMP.json`` (the summary and every stride) in the user's gait folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = folder / f"gait-{summary.site}-{stamp}.json"
    k = 1
    while path.exists():  # two sessions in one second
        k += 1
        path = folder / f"gait-{summary.site}-{stamp}-{k}.json"
    record = {"format": SESSION_FORMAT, "version": 1,
              "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "source": source,
              "summary": summary.__dict__,
              "strides": [[s.ic_s, s.tc_s, s.next_ic_s] for s in events.strides]}
    atomic_write(str(path), [json.dumps(record, indent=1) + "\n"])
    return path


def load_sessions(folder: Path, site: str | None = None) -> list[dict]:
    """A user's stored sessions, oldest first; unreadable files are named, not skipped."""
    out = []
    for path in sorted(folder.glob("gait-*.json")):
        try:
            record = json.loads(path.read_text())
            if record.get("format") != SESSION_FORMAT:
                raise ValueError("not a gait session")
            summary = record["summary"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise HmiError(f"{path} is not a readable gait session ({exc}): move it out of "
                           f"{folder}") from None
        if site is None or summary.get("site") == site:
            out.append({"path": str(path), "date": record.get("date", "?"), **summary})
    return out


def history_lines(sessions: list[dict]) -> list[str]:
    """One line per session: date, site, strides, cadence, stride time and its sd, stance."""
    head = (f"{'date':25s} {'site':6s} {'strides':>7s} {'cadence':>8s} {'stride s':>9s} "
            f"{'sd s':>6s} {'stance %':>8s}")
    rows = [head]
    for s in sessions:
        rows.append(f"{s['date']:25s} {s['site']:6s} {s['strides']:7d} "
                    f"{s['cadence_steps_per_min']:8.1f} {s['stride_time_s']:9.3f} "
                    f"{s['stride_time_sd_s']:6.3f} {s['stance_percent']:8.1f}")
    return rows


def history_plot(path: str, sessions: list[dict], user: str) -> str:
    """Cadence and stride time (mean +- sd) per session."""
    fig, (a, b) = pyplot().subplots(2, 1, figsize=(9, 6), sharex=True)
    x = np.arange(len(sessions))
    a.plot(x, [s["cadence_steps_per_min"] for s in sessions], "o-")
    a.set(ylabel="cadence, steps/min", title=f"gait sessions of {user}")
    b.errorbar(x, [s["stride_time_s"] for s in sessions],
               yerr=[s["stride_time_sd_s"] for s in sessions], fmt="o-", capsize=3)
    b.set(ylabel="stride time, s")
    b.set_xticks(x, [s["date"][:16] for s in sessions], rotation=30, ha="right")
    return save(fig, path)
