"""The live pipeline, wired: ``hmi run`` and ``hmi demo``. :class:`LiveSession` reads the
profile, finds the calibrations, the model and the range of motion, builds every stage and
the output (:func:`build`), runs the ``stream`` loop, reloads the profile when it changes,
and guarantees that whatever way the loop ends - the end of the source, Ctrl-C, SIGTERM, an
emergency stop or an exception in any stage - everything held is released."""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from rich.console import Console

from hmi import bundled
from hmi.actions.bindings import bindings_from_profile
from hmi.actions.engine import ActionEngine, EngineSettings
from hmi.actions.events import Event, EventKind
from hmi.actions.fatigue import FatigueTracker
from hmi.actions.pointer import PointerControl, PointerSettings, gains_from_rom
from hmi.actions.safety import SafeOutput, SafetySettings
from hmi.app.data_home import user_paths
from hmi.app.profile_check import check_profile
from hmi.app.sensor_setup import alignment_for, calibrations_for, latest_rom
from hmi.app.streaming import stop_on_sigterm, stream
from hmi.errors import HmiError
from hmi.feedback.events import EventStream, describe
from hmi.io.sources import Source
from hmi.live.pipeline import RECOGNISER_CHANNELS, LivePipeline, PipelineSettings
from hmi.profiles import schema
from hmi.profiles.sections import settings_from

_POLL_S = 0.02
_RELOAD_EVERY_S = 1.0
_MAX_STAGE_FAULTS = 3
_STAGE_FAULT_WINDOW_S = 10.0


def resolve_profile(name: str, user: str) -> str:
    """A profile given with a path (``./p.toml``, ``profiles/p.toml``) is that file; one named
    without a path is the user's (in their profiles folder, ``.toml`` optional), else one of the
    bundled examples - never a file that happens to lie in the current folder."""
    if os.path.dirname(name):
        if os.path.exists(name):
            return name  # what it is (a folder, not TOML) the loader says
        raise HmiError(f"no profile {name}: check the path, or name a profile of the user's "
                       "(hmi paths) or one of the examples")
    for folder in (user_paths(user).folder / "profiles", bundled.profiles_folder()):
        for candidate in (name, name + ".toml"):
            if (folder / candidate).is_file():
                return str(folder / candidate)
    examples = ", ".join(bundled.example_profiles())
    local = next((c for c in (name, name + ".toml") if os.path.isfile(c)), None)
    here = f"; to use the file in this folder, give ./{local}" if local else ""
    raise HmiError(f"no profile {name!r} among user {user}'s profiles "
                   f"({user_paths(user).folder / 'profiles'}) or the examples ({examples}){here}")


@dataclass
class Built:
    """What the live session built from one profile: the pipeline, the safe output, the profile
    itself and notes for the user."""

    pipeline: LivePipeline
    output: SafeOutput
    profile: dict
    notes: list[str] = field(default_factory=list)

    def same_stages(self, profile: dict) -> bool:
        """A reload keeps the running stages (calibration, fusion, neutral pose, recogniser)
        when the sensors and the model are what they were."""
        return all(profile[k] == self.profile[k] for k in ("sensors", "model")) and \
            bool(profile["bindings"] or profile["safety"]["pause_gesture"]) == \
            (self.pipeline.recognizer is not None)


def build(profile: dict, *, user: str, backend, events: EventStream,
          simulated_seed: int | None = None, stages=None,
          clock: Callable[[], float] = time.monotonic, devices: dict | None = None,
          keep_simulated: bool = True) -> Built:
    """Every stage from a validated profile. ``stages`` (calibrator, fusion, angles,
    recogniser) carries the running ones over on a profile reload; ``clock`` is the host
    clock of the dropout watchdog; ``devices``: the connected devices by sensor id, where the
    source knows them (:class:`hmi.io.device_info.DeviceInfo`); ``keep_simulated``: a calibration
    made on the simulated rigs is saved where the profile names the sensor's file."""
    from hmi.calibration.apply import StreamCalibrator
    from hmi.fusion.body import AngleStage, BodySite
    from hmi.fusion.noise_settings import LIVE_FUSION, for_sensor
    from hmi.fusion.orientation import FusionStage
    from hmi.recognition.onnx_model import GestureModel
    from hmi.recognition.recognizer import StreamRecognizer

    sites = {s["id"]: s["site"] for s in profile["sensors"]}
    model_sensor = profile["model"]["sensor"]
    pointer_cfg, sens, safety = profile["pointer"], profile["sensitivity"], profile["safety"]
    pointer_sensor = pointer_cfg["sensor"] if pointer_cfg["mode"] != "off" else None
    running = stages[3] if stages is not None else None
    # the same checks as profile validate; on a reload, against the running model's labels
    check = check_profile(profile, user=user, simulated=simulated_seed is not None,
                          labels=running.model.labels if running is not None else None)
    notes: list[str] = []
    if stages is None:
        cals, notes = calibrations_for(profile, check.calibration_paths, simulated_seed, devices or {},
                                       keep_simulated)
        mag = {s["id"] for s in profile["sensors"] if s["use_magnetometer"]}
        chains = {sid: for_sensor(cal, replace(LIVE_FUSION, use_magnetometer=sid in mag))
                  for sid, cal in cals.items()}
        fusion = FusionStage(replace(LIVE_FUSION, use_magnetometer=bool(mag)),
                             {sid: c.fusion for sid, c in chains.items()})
        notes += [f"sensor {sid}: {c.describe()}" for sid, c in chains.items()]
        alignments = {}
        for sid, site in sites.items():
            alignments[sid], note = alignment_for(user, sid, BodySite.named(site), cals[sid])
            notes += [note] if note else []
        angles = AngleStage(alignments)
        recognizer = None
        if profile["bindings"] or safety["pause_gesture"]:
            # a model the check could not read (no file yet) is refused here, saying so
            recognizer = StreamRecognizer(GestureModel(str(check.model_path)), RECOGNISER_CHANNELS,
                                          f"sensor {model_sensor}", keep_history=False)
        stages = (StreamCalibrator(cals), fusion, angles, recognizer)
    calibrator, fusion, angles, recognizer = stages
    output = SafeOutput(backend, settings_from(SafetySettings, safety), events)
    gains = (pointer_cfg["gain_px_per_deg"],) * 2
    if sens["scale_from_rom"] and pointer_sensor is not None:
        rom, rom_path = latest_rom(user, sites[pointer_sensor], sens["rom_file"])
        if rom:
            gains = gains_from_rom(rom, backend.screen_px, sens["screen_fraction_of_rom"])
            notes.append(f"pointer gains {gains[0]:.1f} x {gains[1]:.1f} px/deg from {rom_path}")
        else:
            notes.append("no range of motion measured yet (hmi rom): pointer gain "
                         f"{gains[0]:g} px/deg from the profile")
    pointer = None
    if pointer_sensor is not None:
        pointer = PointerControl(settings_from(PointerSettings, pointer_cfg, gain_x_px_per_deg=gains[0],
                                               gain_y_px_per_deg=gains[1]), backend.screen_px)
    toggles = {"recenter": lambda _t: angles.recapture_neutral()}
    if pointer is not None:
        toggles["precision"] = pointer.toggle_precision
    engine = ActionEngine(
        bindings_from_profile(profile),
        settings_from(EngineSettings, sens, safety),
        output, events, FatigueTracker(floor=sens["fatigue_threshold_floor"],
                                       enabled=sens["adapt_to_fatigue"]), toggles)
    settings = settings_from(
        PipelineSettings, safety, pointer_cfg, model_sensor=model_sensor, pointer_sensor=pointer_sensor,
        sensors=tuple(sites), dropout_s=safety["dropout_release_ms"] / 1000.0)
    pipeline = LivePipeline(settings=settings, calibrator=calibrator, fusion=fusion,
                            angles=angles, recognizer=recognizer, pointer=pointer,
                            engine=engine, report=events, mark=events.mark, clock=clock)
    return Built(pipeline, output, profile, notes)


def status_line(built: Built, events: EventStream) -> str:
    """The one-line status the live view shows: mode, pointer, what is held, the last action and
    refusal."""
    engine, pointer = built.pipeline.engine, built.pipeline.pointer
    parts = [f"mode {engine.mode}" + (" (waiting for the neutral pose)"
                                      if engine.waiting_for_neutral else "")]
    if pointer is not None:
        parts.append(f"pointer {pointer.x_px:4.0f},{pointer.y_px:4.0f}"
                     + (" precision" if pointer.precision else "")
                     + (" frozen" if pointer.frozen else ""))
    held = ", ".join(f"{k} {n}" for k, n in built.output.held) or "nothing"
    parts.append(f"held: {held}")
    for kind in (EventKind.ACTION, EventKind.REJECTED):
        last = events.last(kind)
        if last:
            parts.append(describe(last).strip())
    return " | ".join(parts)


class LiveSession:
    """One run of the live pipeline on a profile: what is built from it (:class:`Built`,
    rebuilt on a reload), the global hotkeys, and the reload bookkeeping. ``run`` streams
    the source through it until the source ends (or ``seconds``, Ctrl-C, SIGTERM, the
    emergency stop) and releases everything held on every way out."""

    def __init__(self, *, profile_path: str, backend, user: str, console: Console,
                 events: EventStream, simulated_seed: int | None = None, hotkeys: bool = True,
                 clock: Callable[[], float] = time.monotonic, devices: dict | None = None,
                 keep_simulated: bool = True):
        self.profile_path = profile_path
        self.keep_simulated = keep_simulated
        self.clock = clock
        self.backend = backend
        self.user = user
        self.console = console
        self.events = events
        self.simulated_seed = simulated_seed
        self.devices = devices or {}
        self.profile = schema.load(profile_path)
        self.built = build(self.profile, user=user, backend=backend, events=events,
                           simulated_seed=simulated_seed, clock=clock, devices=self.devices,
                           keep_simulated=keep_simulated)
        for note in self.built.notes:
            console.print(note, markup=False, highlight=False)
        self._want_hotkeys = hotkeys
        self._hotkeys = None
        self._mtime = os.path.getmtime(profile_path)
        self._checked_s = float("-inf")
        self._faults: list[float] = []
        self.stop = None

    def run(self, source: Source, *, seconds: float | None = None, view: bool = True,
            stop=None, sinks=()) -> EventStream:
        """Stream ``source`` through the pipeline; ``sinks`` also get every batch (the
        demo's --record log)."""
        import threading

        self.stop = stop or threading.Event()
        if self._want_hotkeys:
            from hmi.feedback.hotkeys import start_hotkeys

            safety = self.profile["safety"]
            self._hotkeys, line = start_hotkeys({"pause": safety["pause_hotkey"],
                                                 "stop": safety["emergency_hotkey"]})
            self.console.print(line, markup=False, highlight=False)
        # what is built (model, calibrations, filters) stays: out of the collector's way, so
        # that a full collection does not stall an action (bench_live_latency: 20-40 ms spikes)
        gc.collect()
        gc.freeze()
        reason = "exit"
        # SIGTERM and SIGHUP stay caught until close has run: a signal during the cleanup
        # (a 2-s reader join, a slow backend) must not kill the process with a key down
        with stop_on_sigterm(self.stop):
            try:
                stream(source, console=self.console, title="wisp-hmi", seconds=seconds,
                       sinks=[self.step, *sinks], stop=self.stop, view=view, poll_s=_POLL_S,
                       render=self._status)
            except BaseException as exc:
                reason = f"crash: {type(exc).__name__}: {exc}"
                raise
            finally:
                try:
                    self.built.output.close(reason, self.built.pipeline.engine.now_s)
                finally:
                    gc.unfreeze()
                    if self._hotkeys:
                        self._hotkeys.stop()
        return self.events

    def _status(self, _now_s: float) -> str | None:
        """The status line, unless the profile turns it off ([feedback] status_line)."""
        if not self.profile["feedback"]["status_line"]:
            return None
        return status_line(self.built, self.events)

    def step(self, batch, _now_s: float) -> None:
        """One batch through the pipeline, then the hotkeys' commands and the reload check
        (on stream time, so that a replay reloads where the live run did)."""
        pipeline = self.built.pipeline
        try:
            pipeline.process(batch)
            pipeline.tick()
        except Exception as exc:  # noqa: BLE001 - a fault in any stage is the safety layer's to answer
            self._stage_fault(exc)
        engine = pipeline.engine
        for command in self._hotkeys.take() if self._hotkeys else ():
            if command == "pause":
                engine.toggle_pause(engine.now_s, f"hotkey {self.profile['safety']['pause_hotkey']}")
            else:
                engine.emergency_stop(engine.now_s, "emergency stop (hotkey)")
                self.stop.set()
        t = engine.now_s
        if t - self._checked_s >= _RELOAD_EVERY_S:
            self._checked_s = t
            self.maybe_reload()

    def _stage_fault(self, exc: Exception) -> None:
        """A stage raised: everything held is released and said, the batch is dropped and the
        session goes on; more than ``_MAX_STAGE_FAULTS`` within ``_STAGE_FAULT_WINDOW_S`` of
        stream time is not a passing fault, and ends the session (released on the way out)."""
        engine = self.built.pipeline.engine
        t = engine.now_s
        engine.release_all("stage fault", t)
        self.events(Event(EventKind.SAFETY, t, what="stage fault",
                          why=f"{type(exc).__name__}: {exc}; everything released, the batch dropped"))
        self._faults = [f for f in self._faults if t - f < _STAGE_FAULT_WINDOW_S] + [t]
        if len(self._faults) > _MAX_STAGE_FAULTS:
            raise HmiError(f"the live pipeline failed {len(self._faults)} times in "
                           f"{_STAGE_FAULT_WINDOW_S:g} s (last: {type(exc).__name__}: {exc}): "
                           "stopped with everything released; report it with the recording") from exc

    def maybe_reload(self) -> None:
        """A changed profile is read again; an invalid one is refused and the running profile
        stays in force. A valid one releases everything first."""
        try:
            mtime = os.path.getmtime(self.profile_path)
        except OSError:
            return
        if mtime == self._mtime:
            return
        self._mtime = mtime
        old = self.built
        t = old.pipeline.engine.now_s
        # released before anything is built: building (a model, calibrations) takes time
        old.pipeline.engine.release_all("profile reload", t)
        try:
            profile = schema.load(self.profile_path)
            p = old.pipeline
            keep = old.same_stages(profile)
            new = build(profile, user=self.user, backend=self.backend, events=self.events,
                        simulated_seed=self.simulated_seed, clock=self.clock, devices=self.devices,
                        keep_simulated=self.keep_simulated,
                        stages=(p.calibrator, p.fusion, p.angles, p.recognizer) if keep else None)
        except HmiError as exc:
            self.events(Event(EventKind.REJECTED, t, what="profile reload",
                              why=f"{exc}; the running profile stays in force"))
            return
        if keep:  # same sensors: the neutral pose and the mode carry over (new ones need both)
            new.pipeline.engine.waiting_for_neutral = old.pipeline.engine.waiting_for_neutral
            if not new.pipeline.engine.waiting_for_neutral:
                new.pipeline.engine.mode = old.pipeline.engine.mode
        self.built, self.profile = new, profile
        self.events(Event(EventKind.STATUS, t, what="profile reloaded", why=self.profile_path))


def run_live(*, profile_path: str, source: Source, backend, user: str, console: Console,
             events: EventStream, seconds: float | None = None,
             simulated_seed: int | None = None, hotkeys: bool = True, view: bool = True,
             stop=None, sinks=(), on_session: Callable[[LiveSession], None] | None = None,
             keep_simulated: bool = True) -> EventStream:
    """A :class:`LiveSession` on ``profile_path``, run on ``source``. A source that knows its
    devices (a game controller) is opened first: their own calibrations go into the build.
    ``on_session`` gets the session once it is built, before it runs (the workbench's view)."""
    devices = None
    if hasattr(source, "devices"):
        source.open()  # opening again in the stream loop does nothing
        devices = source.devices
    try:
        session = LiveSession(profile_path=profile_path, backend=backend, user=user,
                              console=console, events=events, simulated_seed=simulated_seed,
                              hotkeys=hotkeys, devices=devices, keep_simulated=keep_simulated)
    except BaseException:
        source.close()
        raise
    if on_session is not None:
        on_session(session)
    return session.run(source, seconds=seconds, view=view, stop=stop, sinks=sinks)
