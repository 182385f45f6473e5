"""``hmi ui``: the real command on a real port, driven by httpx and a websockets client - the
address it prints, each security rule, the port rules, the API the page uses, and the live
pipeline started, paused and stopped through it (simulated sensors, dry-run output)."""

import asyncio
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
import websockets
from websockets.exceptions import InvalidStatus

from hmi.web.server import DEFAULT_PORT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_ui(home: Path, *args: str) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "WISP_HMI_HOME": str(home)}
    proc = subprocess.Popen([sys.executable, "-m", "hmi", "ui", "--no-browser", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    if not line:
        proc.kill()
        raise AssertionError(f"hmi ui printed nothing: {proc.stderr.read()}")
    return proc, line


def stop_ui(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture(scope="module")
def ui(tmp_path_factory):
    port = free_port()
    home = tmp_path_factory.mktemp("home")
    proc, url = start_ui(home, "--port", str(port), "--trial-seconds", "2")
    token = url.split("token=", 1)[1]
    base = f"http://127.0.0.1:{port}"
    for _ in range(100):  # the address is printed before the server takes requests
        try:
            httpx.get(base + "/api/status", timeout=1.0)
            break
        except httpx.TransportError:
            time.sleep(0.05)
    yield {"proc": proc, "url": url, "token": token, "port": port, "base": base, "home": home,
           "auth": {"Authorization": f"Bearer {token}"}}
    stop_ui(proc)


def test_the_first_line_is_the_address_with_a_fresh_token(ui):
    assert ui["url"].startswith(f"http://127.0.0.1:{ui['port']}/?token=")
    assert len(ui["token"]) >= 40


def test_it_listens_on_the_loopback_address_only(ui):
    port_hex = f"{ui['port']:04X}"
    listening = [line.split()[1] for line in Path("/proc/net/tcp").read_text().splitlines()[1:]
                 if line.split()[1].endswith(":" + port_hex) and line.split()[3] == "0A"]
    assert listening == [f"0100007F:{port_hex}"]
    assert not Path("/proc/net/tcp6").exists() or not any(
        line.split()[1].endswith(":" + port_hex) for line in Path("/proc/net/tcp6").read_text().splitlines()[1:])


def test_without_the_token_everything_is_refused(ui):
    for path in ("/", "/api/status", "/static/app.js"):
        r = httpx.get(ui["base"] + path)
        assert r.status_code == 401, path
    assert httpx.post(ui["base"] + "/api/pause").status_code == 401
    wrong = {"Authorization": "Bearer " + "x" * 43}
    assert httpx.get(ui["base"] + "/api/status", headers=wrong).status_code == 401


def test_with_the_token_status_answers_and_pause_succeeds(ui):
    r = httpx.get(ui["base"] + "/api/status", headers=ui["auth"])
    assert r.status_code == 200
    body = r.json()
    assert body["version"] and body["user"] == "default" and body["live"]["running"] is False
    r = httpx.post(ui["base"] + "/api/pause", headers={**ui["auth"], "Origin": ui["base"]})
    assert r.status_code == 200 and r.json()["paused"] is False  # nothing runs: nothing to pause
    assert httpx.post(ui["base"] + "/api/pause", headers=ui["auth"]).status_code == 200  # a script


def test_a_foreign_host_header_is_refused(ui):
    for host in ("evil.example:%d" % ui["port"], "127.0.0.1:1", "localhost"):
        r = httpx.get(ui["base"] + "/api/status", headers={**ui["auth"], "Host": host})
        assert r.status_code == 403, host
    r = httpx.get(ui["base"] + "/api/status", headers={**ui["auth"], "Host": f"localhost:{ui['port']}"})
    assert r.status_code == 200


def test_a_foreign_origin_cannot_change_anything(ui):
    for origin in ("http://evil.example", f"http://127.0.0.1:{ui['port'] + 1}", "null"):
        r = httpx.post(ui["base"] + "/api/pause", headers={**ui["auth"], "Origin": origin})
        assert r.status_code == 403, origin
    r = httpx.post(ui["base"] + "/api/run/start", json={"profile": "head-mouse", "source": "sim:"},
                   headers={**ui["auth"], "Origin": "http://evil.example"})
    assert r.status_code == 403
    assert httpx.get(ui["base"] + "/api/status", headers=ui["auth"]).json()["live"]["running"] is False


def test_the_first_visit_trades_the_token_for_a_strict_cookie(ui):
    r = httpx.get(ui["url"])
    assert r.status_code == 303 and r.headers["location"] == "/"
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "samesite=strict" in cookie.lower() and ui["token"] in cookie
    name = cookie.split("=", 1)[0]
    page = httpx.get(ui["base"] + "/", cookies={name: ui["token"]})
    assert page.status_code == 200 and "wisp-hmi workbench" in page.text
    assert httpx.get(ui["base"] + "/static/vendor/uPlot.iife.min.js", cookies={name: ui["token"]}).status_code == 200


def _ws(url: str, **headers):
    async def go():
        async with websockets.connect(url, additional_headers=headers, open_timeout=5) as ws:
            return await asyncio.wait_for(ws.recv(), 5)
    return asyncio.run(go())


def _upgrade(port: int, path: str, host: str, origin: str) -> int:
    """The status line's code of a plain WebSocket upgrade request (any Host, any Origin)."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n"
                      "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                      f"Sec-WebSocket-Version: 13\r\nOrigin: {origin}\r\n\r\n").encode())
        return int(sock.recv(200).split()[1])


def test_the_websocket_needs_the_token_and_its_own_origin(ui):
    own, port, token = ui["base"], ui["port"], ui["token"]
    here = f"127.0.0.1:{port}"
    assert _upgrade(port, "/ws", here, own) == 403  # no token (refused like every other)
    assert _upgrade(port, f"/ws?token={token}", here, "http://evil.example") == 403
    assert _upgrade(port, f"/ws?token={token}", "evil.example", own) == 403
    assert _upgrade(port, f"/ws?token={token}", here, own) == 101
    with pytest.raises(InvalidStatus):
        _ws(f"ws://{here}/ws", Origin=own)
    message = _ws(f"ws://{here}/ws?token={token}", Origin=own)
    assert '"status"' in message and '"events"' in message


def test_a_busy_port_is_one_line_and_the_default_moves_to_the_next(tmp_path, ui):
    proc = subprocess.run([sys.executable, "-m", "hmi", "ui", "--no-browser", "--port", str(ui["port"])],
                          env={**os.environ, "WISP_HMI_HOME": str(tmp_path)}, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().count("\n") == 0 and f"port {ui['port']} is in use" in proc.stderr
    with socket.socket() as busy:
        try:
            busy.bind(("127.0.0.1", DEFAULT_PORT))
        except OSError:
            pytest.skip(f"port {DEFAULT_PORT} is taken on this machine already")
        busy.listen(1)
        second, url = start_ui(tmp_path)
        try:
            assert url.startswith("http://127.0.0.1:") and f":{DEFAULT_PORT}/" not in url
            assert f"port {DEFAULT_PORT} is busy: using" in second.stderr.readline()
        finally:
            stop_ui(second)


def _wait(ui, test, seconds=20.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        status = httpx.get(ui["base"] + "/api/status", headers=ui["auth"]).json()
        if test(status):
            return status
        time.sleep(0.1)
    raise AssertionError(f"not reached in {seconds} s: {status}")


def test_the_live_pipeline_runs_pauses_and_stops_from_the_api(ui):
    post = lambda path, **kw: httpx.post(ui["base"] + path, headers=ui["auth"], timeout=30, **kw)  # noqa: E731
    r = post("/api/run/start", json={"profile": "head-mouse", "source": "sim:?wisps=1", "output": "dry-run"})
    assert r.status_code == 200, r.text
    assert post("/api/run/start", json={"profile": "head-mouse", "source": "sim:"}).json()["error"] \
        == "the live pipeline runs already: stop it first"
    # the rate is counted over the last 2 s: full once the stream has run that long
    status = _wait(ui, lambda s: s["live"].get("sensors") and s["live"]["mode"] != "paused"
                   and s["live"]["sensors"][0]["rate_hz"] > 30)
    assert status["live"]["sensors"][0]["id"] == 1 and status["live"]["sensors"][0]["rate_hz"] < 45
    assert post("/api/pause").json()["paused"] is True
    _wait(ui, lambda s: s["live"]["mode"] == "paused")
    assert post("/api/emergency-stop").json()["stopped"] is True
    status = _wait(ui, lambda s: not s["live"]["running"])
    assert status["live"]["ended"] == "stopped"
    # the simulated sensor's calibration is not left where the user's real one belongs
    assert not (ui["home"] / "users" / "default" / "calibrations" / "wisp-1.json").exists()
    # a simulated controller says its charge in percent
    assert post("/api/run/start", json={"profile": "head-mouse", "source": "sim:?device=dualsense-bt&battery=60",
                                        "output": "dry-run"}).status_code == 200
    status = _wait(ui, lambda s: s["live"].get("sensors") and s["live"]["sensors"][0]["battery_percent"] is not None)
    # the DualSense reports tens (level x 10 + 5), on battery over Bluetooth
    assert status["live"]["sensors"][0]["battery_percent"] == 65
    post("/api/run/stop")
    bad = post("/api/run/start", json={"profile": "no-such", "source": "sim:"})
    assert bad.status_code == 400 and "no profile 'no-such'" in bad.json()["error"]


def test_two_tabs_editing_one_profile_get_a_conflict_not_a_lost_edit(ui):
    post = lambda path, **kw: httpx.post(ui["base"] + path, headers=ui["auth"], **kw)  # noqa: E731
    assert post("/api/profiles/head-mouse/copy", json={"as": "tabs"}).status_code == 200
    tab_a = httpx.get(ui["base"] + "/api/profiles/tabs", headers=ui["auth"]).json()
    tab_b = dict(tab_a)
    r = httpx.put(ui["base"] + "/api/profiles/tabs", headers=ui["auth"],
                  json={"version": tab_a["version"], "changes": {"pointer.dead_zone_dps": 4.0}})
    assert r.status_code == 200
    r = httpx.put(ui["base"] + "/api/profiles/tabs", headers=ui["auth"],
                  json={"version": tab_b["version"], "changes": {"pointer.dead_zone_dps": 6.0}})
    assert r.status_code == 409 and "reload it" in r.json()["error"]
    now = httpx.get(ui["base"] + "/api/profiles/tabs", headers=ui["auth"]).json()
    assert now["profile"]["pointer"]["dead_zone_dps"] == 4.0
    r = httpx.put(ui["base"] + "/api/profiles/tabs", headers=ui["auth"], content=b"not json")
    assert r.status_code == 400 and r.json()["error"] == "the request body is not JSON"


def test_only_files_inside_the_users_folder_are_shown(ui):
    for path in ("..%2F..%2Fetc%2Fpasswd", "%2Fetc%2Fpasswd", "profiles/tabs.toml", "no-such.png"):
        r = httpx.get(ui["base"] + "/api/files/" + path, headers=ui["auth"])
        assert r.status_code == 404, path
        assert "error" in r.json()


def test_the_guided_jobs_refuse_what_they_cannot_do_before_starting(ui):
    post = lambda path, body: httpx.post(ui["base"] + path, headers=ui["auth"], json=body)  # noqa: E731
    r = post("/api/calibration/7/gyro", {"simulate": True})
    assert r.status_code == 400 and "calibrate the accelerometer first" in r.json()["error"]
    r = post("/api/calibration/7/accel", {"recording": "/etc/passwd"})
    assert r.status_code == 400 and "absolute path" in r.json()["error"]
    r = post("/api/calibration/7/accel", {"recording": "../../x.csv"})
    assert r.status_code == 400 and "leaves the user's data folder" in r.json()["error"]
    r = post("/api/calibration/7/level", {"simulate": True})
    assert r.status_code == 400 and "no calibration step 'level'" in r.json()["error"]
    r = post("/api/rom", {"site": "knee", "simulate": True})
    assert r.status_code == 400 and "knee" in r.json()["error"]
    r = post("/api/gait", {"site": "head", "simulate": True})
    assert r.status_code == 400 and "foot or a shank" in r.json()["error"]
    r = post("/api/gestures/train", {"repeats": "sometimes"})
    assert r.status_code == 400 and "give repeats as true" in r.json()["error"]
    r = post("/api/gestures/record", {"gestures": "nod", "takes": "three", "simulate": True})
    assert r.status_code == 400 and "not what the page sends" in r.json()["error"]
    r = post("/api/gestures/record", {"gestures": "nod,nod", "simulate": True})
    assert r.status_code == 400 and "each once" in r.json()["error"]
    assert httpx.get(ui["base"] + "/api/status", headers=ui["auth"]).json()["jobs"] is None


def test_a_live_rotation_that_never_points_north_is_refused_and_nothing_is_stored(ui):
    post = lambda path, body: httpx.post(ui["base"] + path, headers=ui["auth"], json=body)  # noqa: E731
    cal = ui["home"] / "users" / "default" / "calibrations" / "wisp-1.json"
    before = cal.read_bytes() if cal.exists() else None
    assert post("/api/calibration/1/mag", {"source": "sim:?wisps=1", "seconds": 2}).status_code == 400
    r = post("/api/calibration/1/mag", {"source": "sim:?wisps=1", "seconds": 6})
    assert r.status_code == 200, r.text
    status = _wait(ui, lambda s: s["jobs"] and not s["jobs"]["running"], 60)
    job = status["jobs"]
    assert job["kind"] == "calibrate mag"
    assert any("closest to north" in line for line in job["lines"])  # the coverage as it turned
    assert "barely changed: rotate until that axis has pointed north and south" in job["error"]
    assert (cal.read_bytes() if cal.exists() else None) == before  # the calibration is untouched
    assert list((ui["home"] / "users" / "default" / "recordings" / "calibration").glob("*mag-rotation*.csv"))
