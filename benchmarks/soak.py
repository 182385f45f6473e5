"""Hours of use, simulated: ``python benchmarks/soak.py --minutes 60 --seed 1``.

A child process runs the live pipeline (``LiveSession``, the head-mouse profile, the bundled
model, the dry-run backend) on 15 simulated WISPs - WISP 1 on the demo user's head, nodding,
tilting, circling, shaking and pointing - as fast as the machine runs it, on a clock that
follows stream time, so that every run of the same seed is the same. Faults are injected on a
schedule of stream times: radio loss bursts, corruption bursts, unplug and replug (the link
drops, a frame is torn), a stalled sensor, low battery, profile reloads (valid and invalid),
an exception inside a stage. The decoder's output is checked against what the simulator sent
(``invented_samples``). The parent ends the child with SIGTERM once it has passed the minutes
asked for, then replays the child's recording log through a new session with the same profile
changes and stage faults at the same stream times, and compares the actions.

Last line of output: one JSON object (sim_minutes, faults_injected, presses, releases,
held_at_end, rss_growth_mb, invented_samples, actions_replay_equal, ...). Simulated figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter

import numpy as np

from hmi import bundled
from hmi.io.protocol import SENSOR_FRAME_LEN
from hmi.io.samples import LinkEvent, StreamBatch

FRAMES_PER_POLL = 4  # 0.2 s of stream a poll, as the live reader sees it


class StreamClock:
    """The host clock the session sees: stream time, so that a replay sees the same."""

    def __init__(self):
        self.t_s = 0.0

    def __call__(self) -> float:
        return self.t_s


def schedule(minutes: float, seed: int) -> list[tuple[float, float, str]]:
    """(start_s, duration_s, kind) for every fault, drawn from the seed; the first 60 s clean
    (the neutral pose is captured)."""
    rng = np.random.default_rng([seed, 99])
    kinds = ["loss", "corrupt", "unplug", "stall", "low_battery", "reload_valid", "reload_invalid",
             "stage_exception"]
    out, t = [], 60.0
    while t < minutes * 60 - 20:
        kind = kinds[len(out) % len(kinds)]
        duration = {"loss": 4.0, "corrupt": 3.0, "unplug": 2.5, "stall": 1.5, "low_battery": 3.0}.get(kind, 0.0)
        out.append((t, duration, kind))
        t += float(rng.uniform(15.0, 45.0))
    return out


class Faults:
    """The faults that act on the session itself, repeated in the replay at the same stream
    times: profile edits and a stage that raises."""

    def __init__(self, plan, profile_path: str, original: str):
        self.plan = [(t, d, k) for t, d, k in plan if k in ("reload_valid", "reload_invalid", "stage_exception")]
        self.profile_path, self.original = profile_path, original
        self._next = 0
        self._edits = 0
        self.raise_now = False

    def at(self, t_s: float) -> None:
        while self._next < len(self.plan) and self.plan[self._next][0] <= t_s:
            kind = self.plan[self._next][2]
            self._next += 1
            if kind == "stage_exception":
                self.raise_now = True
                continue
            text = self.original if self._edits % 2 else (
                self.original.replace("gain_px_per_deg = 14.0", "gain_px_per_deg = 11.0")
                if kind == "reload_valid" else self.original.replace('site = "head"', 'site = "elbow"'))
            self._edits += 1
            with open(self.profile_path, "w", encoding="utf-8") as f:
                f.write(text)
            stamp = 1_000_000_000 + self._edits  # a new mtime for every edit, whatever the clock
            os.utime(self.profile_path, ns=(stamp * 10**9, stamp * 10**9))


def patch_stage(faults: Faults) -> None:
    """The fusion stage raises once each time the schedule says so."""
    from hmi.fusion.orientation import FusionStage

    original = FusionStage.process

    def process(self, block):
        if faults.raise_now:
            faults.raise_now = False
            raise RuntimeError("injected stage fault")
        return original(self, block)

    FusionStage.process = process


class FaultySimSource:
    """15 simulated WISPs -> bytes, with the byte-level faults of the schedule -> the real
    decoder; every decoded packet is checked against what was sent."""

    description = "soak"

    def __init__(self, seed: int, plan, clock: StreamClock, faults: Faults, seconds: float):
        from hmi.io.decoder import StreamDecoder
        from hmi.simulator.head_user import demo_system

        self.system = demo_system(seed, 15, repeats=int(seconds // 30) + 2)  # a script every 30 s
        self.decoder = StreamDecoder()
        self.plan, self.clock, self.faults = plan, clock, faults
        self.rng = np.random.default_rng([seed, 5])
        self.limit_s = seconds
        self.injected: Counter = Counter()
        self.invented_samples = 0
        self._sent: dict = {}
        self._started: set = set()
        self._head = next(w for w in self.system.wisps if w.sensor_id == 1)
        self._head_v0 = self._head.battery_v0
        self._unplugged = False

    @property
    def counters(self):
        return self.decoder.counters

    @property
    def finished(self) -> bool:
        return self.clock.t_s >= self.limit_s

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def _active(self, t_s: float) -> set[str]:
        on = set()
        for start, duration, kind in self.plan:
            if start <= t_s < start + duration:
                on.add(kind)
            if start <= t_s and (start, kind) not in self._started:
                self._started.add((start, kind))
                self.injected[kind] += 1
        return on

    def poll(self, _timeout_s: float) -> StreamBatch:
        step = self.system.step(FRAMES_PER_POLL)
        t = float(step.due_host_s[-1])
        self.clock.t_s = t
        self.faults.at(t)
        on = self._active(t)
        self._head.battery_v0 = 3.3 if "low_battery" in on else self._head_v0
        sent = step.sent
        for sid, frame, counts, lost in zip(sent.sensor_id, sent.frame, sent.counts, sent.dropped):
            if not lost:
                self._sent[(int(sid), int(frame) % 65536)] = counts.tobytes()
        if len(self._sent) > 20_000:  # only the last seconds can still arrive
            self._sent = dict(list(self._sent.items())[-5_000:])
        ids = sent.sensor_id[~sent.dropped]
        chunks = [step.data[i:i + SENSOR_FRAME_LEN] for i in range(0, len(step.data), SENSOR_FRAME_LEN)]
        if "stall" in on:
            chunks = [c for c, sid in zip(chunks, ids) if sid != 1]
        if "loss" in on:
            chunks = [c for c in chunks if self.rng.random() > 0.5]
        data = bytearray(b"".join(chunks))
        if "corrupt" in on and data:
            hit = self.rng.integers(0, len(data), max(1, len(data) // 100))
            for i in hit:
                data[i] ^= int(self.rng.integers(1, 256))
        links = []
        if "unplug" in on:
            if not self._unplugged:
                links.append(LinkEvent("disconnected", t, "soak: unplugged"))
                data = data[: len(data) // 2 + 7]  # the frame on the wire when it went is torn
            else:
                data = bytearray()
        elif self._unplugged:
            links.append(LinkEvent("connected", t, "soak: plugged in again"))
        self._unplugged = "unplug" in on
        batch = self.decoder.feed(bytes(data), t)
        for block in batch.blocks:
            for i in range(0, len(block), 2):
                key = (block.sensor_id, int(block.sample_index[i] // 2) % 65536)
                if self._sent.get(key) != block.counts[i:i + 2].tobytes():
                    self.invented_samples += 2
        return StreamBatch(blocks=batch.blocks, gaps=batch.gaps, links=tuple(links) + tuple(batch.links))


class LogReplaySource:
    """The child's log, batch by batch as recorded (blocks of one batch share their host
    time), on the same stream clock."""

    description = "soak replay"

    def __init__(self, path: str, clock: StreamClock, faults: Faults):
        from hmi.io.recording import read_log

        log = read_log(path)
        items = [(float(b.host_t_s[0]), 0, b) for b in log.blocks if len(b)]
        items += [(g.host_t_s, 1, g) for g in log.gaps] + [(x.host_t_s, 2, x) for x in log.links]
        items.sort(key=lambda item: (item[0], item[1]))
        self._items, self._next = items, 0
        self.clock, self.faults = clock, faults
        self.counters = log.counters

    @property
    def finished(self) -> bool:
        return self._next >= len(self._items)

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def poll(self, _timeout_s: float) -> StreamBatch:
        if self.finished:
            return StreamBatch()
        t = self._items[self._next][0]
        parts = {0: [], 1: [], 2: []}
        while self._next < len(self._items) and self._items[self._next][0] == t:
            parts[self._items[self._next][1]].append(self._items[self._next][2])
            self._next += 1
        self.clock.t_s = t
        self.faults.at(t)
        return StreamBatch(blocks=tuple(parts[0]), gaps=tuple(parts[1]), links=tuple(parts[2]))


def session(source, clock, profile_path: str, actions_path: str, home: str, sinks=()):
    """A live session on ``source`` with the dry-run backend writing every op but moves."""
    from rich.console import Console

    from hmi.app.live_session import LiveSession
    from hmi.feedback.events import EventStream
    from hmi.output.dry_run import DryRunOutput

    os.environ["WISP_HMI_HOME"] = home
    out = open(actions_path, "w", encoding="utf-8")
    try:
        live = LiveSession(profile_path=profile_path, backend=DryRunOutput(out, moves=False),
                           user="soak", console=Console(file=open(os.devnull, "w")),
                           events=EventStream([]), simulated_seed=1, hotkeys=False, clock=clock)
        live.run(source, view=False, sinks=sinks)
    finally:
        out.close()


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def child(args) -> None:
    from hmi.io.recording import LogWriter

    plan = schedule(args.minutes, args.seed)
    clock = StreamClock()
    faults = Faults(plan, args.profile, args.original_text)
    patch_stage(faults)
    source = FaultySimSource(args.seed, plan, clock, faults, seconds=args.minutes * 60 + 120)
    writer = LogWriter(args.log, source="soak")
    marks = {"next": 60.0}

    def report(batch, _now):
        writer.write(batch, clock.t_s, source.counters)
        if clock.t_s >= marks["next"]:
            marks["next"] += 60.0
            print(json.dumps({"sim_s": clock.t_s, "rss_mb": rss_mb(), "invented": source.invented_samples,
                              "faults": dict(source.injected)}), flush=True)

    try:
        session(source, clock, args.profile, args.actions, args.home, sinks=[report])
    finally:
        writer.close(source.counters, clock.t_s)
        print(json.dumps({"done_s": clock.t_s, "rss_mb": rss_mb(), "invented": source.invented_samples,
                          "faults": dict(source.injected)}), flush=True)


def ops(path: str) -> list[dict]:
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    for hidden in ("--log", "--profile", "--actions", "--home", "--original-text"):
        p.add_argument(hidden, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        child(args)
        return
    work = tempfile.mkdtemp(prefix="hmi-soak-")
    original = (bundled.profiles_folder() / "head-mouse.toml").read_text()
    profile = os.path.join(work, "profile.toml")
    with open(profile, "w") as f:
        f.write(original)
    paths = {k: os.path.join(work, v) for k, v in (("log", "soak.wlog"), ("actions", "live.jsonl"),
                                                   ("home", "home"))}
    started = time.monotonic()
    proc = subprocess.Popen([sys.executable, __file__, "--child", "--minutes", str(args.minutes), "--seed",
                             str(args.seed), "--profile", profile, "--original-text", original,
                             *(x for k, v in paths.items() for x in (f"--{k}", v))],
                            stdout=subprocess.PIPE, text=True)
    reports = []
    for line in proc.stdout:
        reports.append(json.loads(line))
        print(line.strip(), flush=True)
        if reports[-1].get("sim_s", 0) >= args.minutes * 60:
            proc.send_signal(signal.SIGTERM)  # the end of the session, as a service manager ends it
    proc.wait()
    wall_s = time.monotonic() - started
    last = reports[-1]
    # the replay: the same profile edits and stage faults at the same stream times
    with open(profile, "w") as f:
        f.write(original)
    os.utime(profile, ns=(10**18, 10**18))
    clock = StreamClock()
    faults = Faults(schedule(args.minutes, args.seed), profile, original)
    patch_stage(faults)
    replayed = os.path.join(work, "replay.jsonl")
    session(LogReplaySource(paths["log"], clock, faults), clock, profile, replayed, paths["home"])
    live, again = ops(paths["actions"]), ops(replayed)
    down = Counter((o["op"], o.get("key", o.get("button"))) for o in live if o.get("down") is True)
    up = Counter((o["op"], o.get("key", o.get("button"))) for o in live if o.get("down") is False)
    after5 = next((r["rss_mb"] for r in reports if r.get("sim_s", 0) >= 300), reports[0]["rss_mb"])
    result = {
        "sim_minutes": round(last["done_s"] / 60, 2), "wall_s": round(wall_s, 1), "seed": args.seed,
        "faults_injected": last["faults"], "presses": sum(down.values()), "releases": sum(up.values()),
        "held_at_end": sum(max(0, down[k] - up[k]) for k in down),
        "rss_growth_mb": round(last["rss_mb"] - after5, 2), "invented_samples": last["invented"],
        "actions": len(live), "actions_replay_equal": live == again, "child_exit": proc.returncode,
    }
    shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
