"""The workbench in a real browser: Playwright drives Debian's chromium through the flows on the
simulator - record three gestures x three takes, train with progress, bind a gesture to a key in
a copy of an example profile, apply it on trial and let it revert, apply and keep, roll back,
try it live with dry-run output - and checks every page: no console errors, Tab reaches every
control, axe-core (served from this folder) finds no serious or critical violation. Screenshots
of every page go to build/test-artifacts/workbench/."""

import json
import os
import re
import time
from pathlib import Path

import pytest

from tests.test_workbench_server import free_port, start_ui, stop_ui

CHROMIUM = "/usr/bin/chromium"
AXE = Path(__file__).parent / "web_vendor" / "axe.min.js"
ARTIFACTS = Path(__file__).parent.parent / "build" / "test-artifacts" / "workbench"
PAGES = ("live", "run", "profile", "gestures", "calibration", "rom", "gait")

playwright_api = pytest.importorskip("playwright.sync_api")
if not os.path.exists(CHROMIUM):
    pytest.skip("the browser tests need Debian's chromium (./run test installs it as root: "
                "apt-get install chromium)", allow_module_level=True)


@pytest.fixture(scope="module")
def ui(tmp_path_factory):
    port = free_port()
    home = tmp_path_factory.mktemp("home")
    proc, url = start_ui(home, "--port", str(port), "--trial-seconds", "3")
    yield {"url": url, "base": f"http://127.0.0.1:{port}", "home": home}
    stop_ui(proc)


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                              args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, ui):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = context.new_page()
    pg.problems = []
    # a refusal the flows provoke on purpose (a change that would lock the user out) is a 400
    # the browser logs; everything else logged as an error is a problem
    provoked = re.compile(r"Failed to load resource: the server responded with a status of 40[09]")
    pg.on("console", lambda m: pg.problems.append(f"console {m.type}: {m.text}")
          if m.type == "error" and not provoked.search(m.text) else None)
    pg.on("pageerror", lambda e: pg.problems.append(f"page error: {e}"))
    outside = []
    pg.on("request", lambda r: outside.append(r.url) if not r.url.startswith((ui["base"], "ws://127.0.0.1",
                                                                               "data:", "blob:")) else None)
    pg.outside = outside
    pg.goto(ui["url"])
    pg.wait_for_selector("#who:has-text('user default')")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    yield pg
    context.close()


def go(page, name: str) -> None:
    page.evaluate(f"location.hash = '#{name}'")
    page.wait_for_selector(f"#page-{name}:not([hidden])")


def shot(page, name: str) -> None:
    # the header (with the emergency stop) sticks to the window's top; a full-page picture
    # would show it half-way down, so it stands still for the picture
    page.evaluate("document.querySelector('header').style.position = 'static'")
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)
    page.evaluate("document.querySelector('header').style.position = ''")


def until(page, test, seconds: float, what: str):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = test()
        if value:
            return value
        page.wait_for_timeout(100)
    raise AssertionError(f"{what}: not within {seconds:g} s; message: {page.inner_text('#message')!r}")


def test_1_record_three_gestures_three_takes(page):
    go(page, "gestures")
    page.fill("#rec-gestures", "nod,shake,tilt")
    page.fill("#rec-takes", "3")
    page.check("#rec-simulate")
    page.check("#rec-fast")
    page.click("#rec-start")
    until(page, lambda: "recording done" in page.inner_text("#message"), 60, "the recording")
    rows = page.locator("#takes tbody tr")
    until(page, lambda: rows.count() == 11, 10, "the take list")
    labels = [rows.nth(i).locator("td").first.inner_text() for i in range(rows.count())]
    assert sorted(labels) == ["nod"] * 3 + ["rest"] * 2 + ["shake"] * 3 + ["tilt"] * 3
    assert page.locator("#takes svg.trace").count() == rows.count()
    shot(page, "gestures-recorded")


def test_1b_redo_one_take(page, ui):
    dataset = ui["home"] / "users" / "default" / "recordings" / "gestures"
    row = page.locator("#takes tbody tr", has_text="shake").first
    file = row.locator("td").nth(1).inner_text().split(" ")[0]
    before = (dataset / "shake" / file).read_text()
    row.get_by_role("button", name=re.compile("^Redo")).click()
    until(page, lambda: "recording done" not in page.inner_text("#message"), 10, "the redo's start")
    until(page, lambda: "recording done" in page.inner_text("#message"), 60, "the take again")
    assert (dataset / ".deleted" / "shake" / file).read_text() == before  # nothing is lost
    rows = page.locator("#takes tbody tr")
    until(page, lambda: rows.count() == 11, 10, "the take list")
    shakes = sorted(p.name for p in (dataset / "shake").glob("*.csv"))
    assert len(shakes) == 3 and file not in shakes
    assert (dataset / "shake" / shakes[-1]).read_text() != before


def test_2_train_with_progress_then_see_the_evaluation(page, ui):
    go(page, "gestures")
    page.fill("#train-epochs", "60")
    sent = []  # what the page asks of the server for "no" and "decide" (held back, not trained)

    def hold(route):  # refused as the server refuses a request (a 400 with its one-line error)
        sent.append(route.request.post_data_json)
        route.fulfill(status=400, content_type="application/json", body='{"error": "held back by the test"}')

    page.route("**/api/gestures/train", hold)
    for n, choice in enumerate(("no", ""), start=1):
        page.select_option("#train-repeats", choice)
        page.click("#train")
        until(page, lambda n=n: len(sent) == n, 10, f"the page's request for {choice!r}")
    page.unroute("**/api/gestures/train")
    assert [body["repeats"] for body in sent] == [False, None]  # --no-repeats, decided from the streams
    page.select_option("#train-repeats", "yes")
    page.click("#train")
    until(page, lambda: page.eval_on_selector("#train-progress", "p => p.value") > 0, 120,
          "a training progress line")
    assert "training:" in page.inner_text("#joblines")
    until(page, lambda: "trained models/gestures-" in page.inner_text("#message"), 240, "the training")
    evaluation = page.inner_text("#evaluation")
    assert "Confusion matrix" in evaluation and "False triggers in the rest recordings" in evaluation
    assert re.search(r"accuracy on the takes it was trained on \d+\.\d %", evaluation)
    from hmi.recognition.onnx_model import GestureModel

    newest = max((ui["home"] / "users" / "default" / "models").glob("*.onnx"), key=lambda p: p.stat().st_mtime)
    post = GestureModel(str(newest)).contract["postprocess"]
    assert post["rearm_dip"] > 0 and post["rearm_dip_units"] == "log-odds"  # trained for repeats
    shot(page, "gestures-trained")


def test_2b_a_cancelled_training_writes_no_model(page, ui):
    models = ui["home"] / "users" / "default" / "models"
    before = sorted(p.name for p in models.glob("*.onnx"))
    go(page, "gestures")
    page.fill("#train-epochs", "200")
    page.click("#train")
    until(page, lambda: "training:" in page.inner_text("#joblines"), 120, "a training progress line")
    page.click("#cancel")
    until(page, lambda: "training cancelled: no model written" in page.inner_text("#message"), 30, "the cancel")
    assert sorted(p.name for p in models.glob("*.onnx")) == before


def _open_copy(page, name: str) -> None:
    """Open the user's profile ``name`` and wait until the page has loaded it afresh."""
    go(page, "profile")
    page.wait_for_selector(f"#profile-pick option[value='{name}']", state="attached")
    page.select_option("#profile-pick", name)
    loads = page.eval_on_selector("#profile-editor", "e => parseInt(e.dataset.loads || '0', 10)")
    page.click("#profile-open")
    page.wait_for_function(f"parseInt(document.querySelector('#profile-editor').dataset.loads || '0', 10) > {loads}")
    page.wait_for_selector("#profile-editor:not([hidden])")


def bind(page, gesture: str, key: str) -> None:
    """The gesture's row becomes ``key``; rows of gestures the trained model does not know
    (circle) are removed."""
    rows = page.locator("#bindings tbody tr")
    for i in range(rows.count() - 1, -1, -1):
        if rows.nth(i).locator("[data-f=gesture]").input_value() == "circle":
            rows.nth(i).get_by_role("button", name=re.compile("Remove")).click()
    rows = page.locator("#bindings tbody tr")
    row = next(rows.nth(i) for i in range(rows.count())
               if rows.nth(i).locator("[data-f=gesture]").input_value() == gesture)
    row.locator("[data-f=action]").select_option("key")
    row.locator("[data-f=key]").fill(key)


def test_3_bind_a_gesture_to_a_key_apply_on_trial_and_let_it_revert(page):
    go(page, "profile")
    page.wait_for_selector("#profile-pick option[value='head-mouse']", state="attached")
    page.select_option("#profile-pick", "head-mouse")
    page.click("#profile-open")
    page.wait_for_selector("#profile-copy:not([hidden])")
    page.fill("#copy-name", "carer")
    page.click("#copy-do")
    page.wait_for_selector("#profile-editor:not([hidden])")
    model = page.locator("#profile-model option", has_text="models/gestures-").first.get_attribute("value")
    page.select_option("#profile-model", model)
    bind(page, "tilt", "space")
    page.click("#profile-trial")
    until(page, lambda: page.is_visible("#trialbar"), 10, "the trial bar")
    assert "runs on trial" in page.inner_text("#trialtext")
    shot(page, "profile-on-trial")
    until(page, lambda: "back to the version before the trial" in page.inner_text("#message"), 15,
          "the revert at the countdown's end")
    assert not page.is_visible("#trialbar")
    until(page, lambda: "the trial's time ran out" in page.inner_text("#history"), 10, "the history")


def test_4_a_change_that_locks_the_user_out_is_refused_before_it_is_tried(page, ui):
    rom = ui["home"] / "users" / "default" / "rom"
    rom.mkdir(parents=True, exist_ok=True)
    axes = [{"name": n, "min_deg": -40.0, "max_deg": 40.0, "comfortable_min_deg": -30.0,
             "comfortable_max_deg": 30.0, "repetitions": 3} for n in ("turn", "nod", "tilt")]
    (rom / "rom-head-20261201-100000.json").write_text(json.dumps(
        {"format": "wisp-hmi rom", "version": 1, "site": "head", "complete": True, "axes": axes}))
    _open_copy(page, "carer")
    page.fill("#s-pointer-max_speed_px_per_s-n", "100")
    page.dispatch_event("#s-pointer-max_speed_px_per_s-n", "change")
    until(page, lambda: "needs 19 s to cross" in page.inner_text("#preview"), 10, "the live preview")
    assert "refused" in page.get_attribute("#preview", "class")
    shot(page, "profile-refused")
    page.click("#profile-trial")
    until(page, lambda: "could not reach the whole screen" in page.inner_text("#message"), 10, "the refusal")
    assert not page.is_visible("#trialbar")
    page.fill("#s-pointer-max_speed_px_per_s-n", "1500")
    page.dispatch_event("#s-pointer-max_speed_px_per_s-n", "change")
    until(page, lambda: "reachable at the measured range" in page.inner_text("#preview"), 10, "the preview")
    (rom / "rom-head-20261201-100000.json").unlink()


def test_5_apply_and_keep_then_roll_back(page):
    _open_copy(page, "carer")
    model = page.locator("#profile-model option", has_text="models/gestures-").first.get_attribute("value")
    page.select_option("#profile-model", model)
    bind(page, "tilt", "tab")
    page.fill("#s-pointer-dead_zone_dps-n", "4")
    page.dispatch_event("#s-pointer-dead_zone_dps-n", "change")
    page.click("#profile-trial")
    until(page, lambda: page.is_visible("#trialbar"), 10, "the trial bar")
    page.click("#trialkeep")
    until(page, lambda: "kept" in page.inner_text("#message"), 10, "keeping")
    page.wait_for_timeout(3500)  # past the countdown: nothing reverts
    _open_copy(page, "carer")
    assert page.input_value("#s-pointer-dead_zone_dps-n") == "4"
    keys = [page.locator("#bindings tbody tr").nth(i).locator("[data-f=key]").input_value()
            for i in range(page.locator("#bindings tbody tr").count())]
    assert "tab" in keys
    page.locator("#history tbody tr").nth(1).get_by_role("button", name=re.compile("Diff: changes from")).click()
    until(page, lambda: "dead_zone_dps" in page.inner_text("#diff"), 10, "the diff")
    shot(page, "profile-history")
    oldest = page.locator("#history tbody tr").last
    oldest.get_by_role("button", name=re.compile("Roll back")).click()
    until(page, lambda: "is back to version" in page.inner_text("#message"), 10, "the rollback")
    page.wait_for_timeout(300)
    assert page.input_value("#s-pointer-dead_zone_dps-n") == "2.5"  # the example's value


def test_6_try_it_live_with_no_output(page):
    _open_copy(page, "carer")  # the trained model, tried before it is used for real
    model = page.locator("#profile-model option", has_text="models/gestures-").first.get_attribute("value")
    page.select_option("#profile-model", model)
    bind(page, "tilt", "space")
    page.click("#profile-trial")
    until(page, lambda: page.is_visible("#trialbar"), 10, "the trial bar")
    page.click("#trialkeep")
    go(page, "run")
    page.wait_for_selector("#run-profile option[value='carer']", state="attached")
    page.select_option("#run-profile", "carer")
    page.fill("#run-source", "sim:?wisps=1")
    page.select_option("#run-output", "dry-run")
    page.click("#run-start")
    go(page, "live")
    until(page, lambda: page.locator("#sensors tbody tr").count() > 0, 20, "the sensor table")
    until(page, lambda: "recognised" in page.inner_text("#timeline"), 40, "a recognised gesture")
    shot(page, "live")
    page.keyboard.press("Escape")
    page.focus("#estop")
    page.keyboard.press("Enter")  # the emergency stop, by keyboard
    until(page, lambda: "not running" in page.inner_text("#mode"), 15, "the emergency stop")
    go(page, "run")
    shot(page, "run")


def _images_loaded(page, selector: str) -> int:
    return page.eval_on_selector_all(selector, "imgs => imgs.filter(i => i.complete && i.naturalWidth > 0).length")


def test_7_calibrate_every_step_on_the_simulated_rigs_then_the_report(page):
    go(page, "calibration")
    page.check("#cal-simulate")
    for step in ("accel", "gyro", "mag"):
        page.click(f".cal-run[data-step={step}]")
        verdict = f"#cal-steps tr[data-step={step}] .verdict"
        until(page, lambda verdict=verdict: page.inner_text(verdict) == "within its limit", 120, f"the {step} fit")
    coverage = page.inner_text("#cal-coverage")
    assert "18 still poses" in coverage and "magnetic north" in coverage and "not covered" not in coverage
    page.click("#cal-report")
    until(page, lambda: _images_loaded(page, "#cal-plots img") == 3, 120, "the report's plots")
    shot(page, "calibration")


def test_8_range_of_motion_twice_the_newest_beside_the_one_before(page):
    go(page, "rom")
    page.select_option("#rom-site", "head")
    page.check("#rom-simulate")
    page.check("#rom-fast")
    for n in (1, 2):
        page.fill("#rom-seed", str(n))
        page.click("#rom-start")
        until(page, lambda n=n: page.locator("#rom-sessions tbody tr").count() == n, 120, f"session {n}")
        page.wait_for_timeout(1100)  # the session files are named by the second
    assert "turn" in page.inner_text("#rom-sessions") and "yes" in page.inner_text("#rom-sessions")
    until(page, lambda: _images_loaded(page, "#rom-plots img") == 2, 20, "the two plots")
    shot(page, "rom")


def test_9_gait_sessions_over_days_with_their_plots(page):
    go(page, "gait")
    page.check("#gait-simulate")
    for n in (1, 2):
        page.fill("#gait-seed", str(n))
        page.click("#gait-start")
        until(page, lambda n=n: page.locator("#gait-sessions tbody tr").count() == n, 120, f"walk {n}")
        page.wait_for_timeout(1100)
    cadence = float(page.locator("#gait-sessions tbody tr").first.locator("td").nth(3).inner_text())
    assert 60 < cadence < 160
    assert page.locator("#plot-cadence canvas").count() == 1 and page.locator("#plot-stride canvas").count() == 1
    shot(page, "gait")


def test_every_page_loads_without_a_console_message_of_any_error(browser, ui):
    context = browser.new_context()
    pg = context.new_page()
    messages = []
    pg.on("console", lambda m: messages.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: messages.append(f"page error: {e}"))
    pg.goto(ui["url"])
    for name in PAGES:
        go(pg, name)
        pg.wait_for_timeout(600)
    context.close()
    assert messages == []


def _focusable(page) -> list[str]:
    return page.evaluate("""() => [...document.querySelectorAll('a[href], button, input, select, textarea, [tabindex]')]
        .filter(e => !e.disabled && e.tabIndex >= 0 && e.offsetParent !== null && e.id !== 'main')
        .map(e => e.id || e.getAttribute('aria-label') || e.textContent.trim())""")


@pytest.mark.parametrize("name", PAGES)
def test_every_page_tab_reaches_every_control_and_axe_finds_nothing_serious(page, name):
    go(page, name)
    if name == "profile":
        _open_copy(page, "carer")
    page.wait_for_timeout(300)
    want = _focusable(page)
    page.evaluate("document.activeElement && document.activeElement.blur()")
    page.focus("body")
    seen = []
    for _ in range(len(want) + 15):
        page.keyboard.press("Tab")
        active = page.evaluate("() => { const e = document.activeElement; return e && (e.id || "
                               "e.getAttribute('aria-label') || e.textContent.trim()); }")
        if active in seen and len(seen) >= len(want):
            break
        seen.append(active)
    missing = [w for w in want if w not in seen]
    assert not missing, f"Tab does not reach {missing} on {name}"
    page.add_script_tag(path=str(AXE))
    result = page.evaluate("() => axe.run(document, {resultTypes: ['violations']})")
    serious = [(v["id"], v["help"], [n["target"] for n in v["nodes"]][:3]) for v in result["violations"]
               if v["impact"] in ("serious", "critical")]
    assert not serious, serious
    shot(page, f"page-{name}")
    assert not page.problems, page.problems
    assert not page.outside, f"requests outside the app: {page.outside}"
