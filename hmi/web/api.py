"""The workbench's JSON API and live WebSocket: thin - parse, call :mod:`hmi.app`, answer.

Every failure the app reports is one line in ``{"error": ...}``: 409 for a write made on a
version that is no longer current, 400 for anything else the user can put right (a value of the
wrong kind included). Handlers are plain functions run in a worker thread; the WebSocket is async.
"""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from hmi.app.live_runner import RunRequest
from hmi.app.profile_store import ConflictError
from hmi.app.workbench import Workbench
from hmi.errors import HmiError

STATIC = Path(__file__).parent / "static"
_PUSH_EVERY_S = 0.2


def _clean(value):
    """JSON without NaN or infinities (null instead), for the browser's JSON.parse."""
    if isinstance(value, float):
        return None if math.isnan(value) or math.isinf(value) else value
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _answer(call):
    """Run ``call()``; its result as JSON, an HmiError as a one-line error."""
    try:
        return JSONResponse(_clean(call()))
    except ConflictError as exc:
        return JSONResponse({"error": str(exc)}, status_code=409)
    except HmiError as exc:
        return JSONResponse({"error": str(exc)}, status_code=400)
    except (ValueError, TypeError) as exc:  # a number that is not one, a list that is a string
        return JSONResponse({"error": f"a value in the request is not what the page sends ({exc}): "
                             "reload the page"}, status_code=400)


def routes(bench: Workbench) -> list:
    """Every route of the workbench, bound to ``bench``."""

    def sync(fn, *, body: bool = False):
        async def endpoint(request: Request):
            if body:
                try:
                    data = json.loads(await request.body() or b"{}")
                except ValueError:
                    return JSONResponse({"error": "the request body is not JSON"}, status_code=400)
                if not isinstance(data, dict):
                    return JSONResponse({"error": "the request body must be a JSON object"}, status_code=400)
            else:
                data = {}
            params = dict(request.path_params)
            return await asyncio.to_thread(_answer, lambda: fn(data, **params))
        return endpoint

    def need(data: dict, key: str, kind=str):
        value = data.get(key)
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise HmiError(f"the request needs {key} ({kind.__name__})")
        return value

    # live ------------------------------------------------------------------------------------
    def status(_):
        return bench.status()

    def pause(_):
        return {"paused": bench.runner.pause(), **bench.status()}

    def resume(_):
        return {"resumed": bench.runner.resume(), **bench.status()}

    def emergency(_):
        return {"stopped": bench.runner.emergency_stop(), **bench.status()}

    def run_start(data):
        seconds = data.get("seconds")
        bench.runner.start(RunRequest(profile=need(data, "profile"), source=need(data, "source"),
                                      output=data.get("output", "dry-run"),
                                      seconds=float(seconds) if seconds else None))
        return bench.status()

    def run_stop(_):
        bench.runner.stop()
        return bench.status()

    # profiles --------------------------------------------------------------------------------
    def schema(_):
        from hmi.profiles.schema import ACTIONS, BUTTONS, SECTIONS

        out = {}
        for section, fields in SECTIONS.items():
            out[section or "top"] = {name: {"kind": f.kind.__name__, "default": f.default, "low": f.low,
                                            "high": f.high, "choices": f.choices, "unit": f.unit,
                                            "help": f.help} for name, f in fields.items()}
        return {"sections": out, "actions": ACTIONS, "buttons": BUTTONS}

    def profiles(_):
        return {"profiles": bench.profiles.names()}

    def profile(_, name):
        out = bench.profiles.read(name)
        out["labels"] = _labels(bench, out["profile"])
        return out

    def save(data, name):
        return bench.profiles.save(name, version=need(data, "version"), changes=_changes(data),
                                   text=data.get("text"), why=data.get("why") or "saved in the workbench")

    def preview(data, name):
        return bench.profiles.preview(name, _changes(data) or [])

    def copy(data, name):
        return bench.profiles.copy_example(name, need(data, "as"))

    def trial(data, name):
        return bench.trial.start(name, version=need(data, "version"), changes=_changes(data),
                                 text=data.get("text"), trial_s=float(data.get("trial_s") or bench.trial_s))

    def keep(_):
        return bench.trial.keep()

    def revert(_):
        return bench.trial.revert("reverted from the workbench")

    def history(_, name):
        return {"history": bench.profiles.history(name)}

    def diff(_, name, number):
        return {"diff": bench.profiles.diff(name, int(number))}

    def rollback(data, name):
        return bench.profiles.rollback(name, need(data, "id", int), need(data, "version"))

    def export(_, name):
        return bench.profiles.export(name)

    def import_(data):
        return bench.profiles.import_bundle(need(data, "bundle", dict), data.get("as"))

    # gestures --------------------------------------------------------------------------------
    def takes(_):
        return {"dataset": bench.gestures.dataset, "takes": bench.gestures.takes(),
                "job": bench.jobs.status()}

    def record(data):
        gestures = [g.strip() for g in need(data, "gestures").split(",") if g.strip()]
        return bench.gestures.record(gestures, int(data.get("takes", 3)), simulate=bool(data.get("simulate")),
                                     source=data.get("source") or None, cal=data.get("cal") or None,
                                     sensor=int(data.get("sensor", 1)), fast=bool(data.get("fast")))

    def take_delete(data):
        bench.gestures.delete_take(need(data, "label"), need(data, "file"))
        return takes(data)

    def take_redo(data):
        return bench.gestures.redo(need(data, "label"), need(data, "file"), simulate=bool(data.get("simulate")),
                                   source=data.get("source") or None, cal=data.get("cal") or None,
                                   sensor=int(data.get("sensor", 1)), fast=bool(data.get("fast")),
                                   seed=int(data.get("seed", 1)))

    def take_relabel(data):
        bench.gestures.relabel_take(need(data, "label"), need(data, "file"), need(data, "to"))
        return takes(data)

    def train(data):
        repeats = data.get("repeats")
        if repeats is not None and not isinstance(repeats, bool):
            raise HmiError("give repeats as true (each repetition a gesture), false (never) or null (decide from "
                           "the streams)")
        return bench.gestures.train(seed=int(data.get("seed", 0)), epochs=data.get("epochs"),
                                    members=data.get("members"), repeats=repeats)

    def models(_):
        return {"models": bench.gestures.models()}

    def cancel(_):
        bench.jobs.cancel()
        return {"job": bench.jobs.status()}

    # calibration, range of motion, gait ----------------------------------------------------
    def calibration(_, sensor):
        return bench.calibration.state(int(sensor))

    def calibrate(data, sensor, step):
        return bench.calibration.start(step, int(sensor), simulate=bool(data.get("simulate")),
                                       recording=data.get("recording") or None, runs=data.get("runs") or None,
                                       source=data.get("source") or None,
                                       seconds=float(data.get("seconds") or 90.0), seed=int(data.get("seed", 1)))

    def rom(_):
        return {"sessions": bench.rom.sessions()}

    def rom_start(data):
        return bench.rom.start(sensor=int(data.get("sensor", 1)), site=need(data, "site"),
                               simulate=bool(data.get("simulate")), source=data.get("source") or None,
                               cal=data.get("cal") or None, fast=bool(data.get("fast")),
                               seed=int(data.get("seed", 1)))

    def gait(_):
        return {"sessions": bench.gait.sessions()}

    def gait_start(data):
        return bench.gait.start(site=need(data, "site"), simulate=bool(data.get("simulate")),
                                recording=data.get("recording") or None, cal=data.get("cal") or None,
                                sensor=data.get("sensor"), seed=int(data.get("seed", 1)))

    async def user_file(request: Request):
        try:
            path = await asyncio.to_thread(bench.user_file, request.path_params["path"])
        except HmiError as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)
        return FileResponse(path, headers={"Cache-Control": "no-store"})

    async def index(_request):
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def live(websocket: WebSocket):
        await websocket.accept()
        seq = 0
        try:
            while True:
                seq, events, samples = bench.runner.since(seq)
                await websocket.send_text(json.dumps(_clean({"status": bench.status(), "events": events,
                                                             "samples": samples})))
                await asyncio.sleep(_PUSH_EVERY_S)
        except (WebSocketDisconnect, RuntimeError):
            return

    post = ["POST"]
    return [
        Route("/", index),
        Route("/api/status", sync(status)),
        Route("/api/pause", sync(pause), methods=post),
        Route("/api/resume", sync(resume), methods=post),
        Route("/api/emergency-stop", sync(emergency), methods=post),
        Route("/api/run/start", sync(run_start, body=True), methods=post),
        Route("/api/run/stop", sync(run_stop), methods=post),
        Route("/api/schema", sync(schema)),
        Route("/api/profiles", sync(profiles)),
        Route("/api/profiles/import", sync(import_, body=True), methods=post),
        Route("/api/profiles/{name}", sync(profile)),
        Route("/api/profiles/{name}", sync(save, body=True), methods=["PUT"]),
        Route("/api/profiles/{name}/copy", sync(copy, body=True), methods=post),
        Route("/api/profiles/{name}/preview", sync(preview, body=True), methods=post),
        Route("/api/profiles/{name}/trial", sync(trial, body=True), methods=post),
        Route("/api/profiles/{name}/history", sync(history)),
        Route("/api/profiles/{name}/diff/{number:int}", sync(diff)),
        Route("/api/profiles/{name}/rollback", sync(rollback, body=True), methods=post),
        Route("/api/profiles/{name}/export", sync(export)),
        Route("/api/trial/keep", sync(keep), methods=post),
        Route("/api/trial/revert", sync(revert), methods=post),
        Route("/api/gestures/takes", sync(takes)),
        Route("/api/gestures/record", sync(record, body=True), methods=post),
        Route("/api/gestures/takes/delete", sync(take_delete, body=True), methods=post),
        Route("/api/gestures/takes/relabel", sync(take_relabel, body=True), methods=post),
        Route("/api/gestures/takes/redo", sync(take_redo, body=True), methods=post),
        Route("/api/gestures/train", sync(train, body=True), methods=post),
        Route("/api/jobs/cancel", sync(cancel), methods=post),
        Route("/api/models", sync(models)),
        Route("/api/calibration/{sensor:int}", sync(calibration)),
        Route("/api/calibration/{sensor:int}/{step}", sync(calibrate, body=True), methods=post),
        Route("/api/rom", sync(rom)),
        Route("/api/rom", sync(rom_start, body=True), methods=post),
        Route("/api/gait", sync(gait)),
        Route("/api/gait", sync(gait_start, body=True), methods=post),
        Route("/api/files/{path:path}", user_file),
        WebSocketRoute("/ws", live),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]


def _changes(data: dict) -> list | None:
    """``changes`` as [(dotted field, value)] from {"field": value} or [[field, value]]."""
    changes = data.get("changes")
    if changes is None:
        return None if "text" in data else []
    if isinstance(changes, dict):
        return list(changes.items())
    if isinstance(changes, list) and all(isinstance(c, list) and len(c) == 2 for c in changes):
        return [tuple(c) for c in changes]
    raise HmiError("changes must be an object of field: value")


def _labels(bench: Workbench, profile: dict) -> list[str]:
    """The gestures the profile's model knows (for the binding table's choices)."""
    from hmi.app.profile_check import check_profile

    try:
        return [x for x in (check_profile(profile, user=bench.user).labels or []) if x != "rest"]
    except HmiError:
        return []
