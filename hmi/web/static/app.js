// wisp-hmi workbench: one page, four views, the JSON API under /api/ and the live WebSocket /ws.
// Everything the page changes goes through the API, which calls the same code as the commands.
"use strict";

const $ = (sel) => document.querySelector(sel);
const el = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") node.textContent = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else if (v !== null && v !== undefined && v !== false) node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) node.append(c);
  return node;
};

const state = { status: null, profile: null, draft: null, schema: null, lastJobEnd: null, plots: {} };

function say(text, kind = "done") {
  const m = $("#message");
  m.className = "message " + kind;
  m.textContent = text;
}

async function api(method, path, body) {
  const options = { method, headers: {}, credentials: "same-origin" };
  if (body !== undefined) {
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  const response = await fetch(path, options);
  let data = {};
  try { data = await response.json(); } catch (e) { data = { error: response.statusText }; }
  if (!response.ok) {
    const error = new Error(data.error || response.statusText);
    error.status = response.status;
    throw error;
  }
  return data;
}

async function startJob(path, body, done) {
  // the page started it: its end is announced however quickly it comes
  const out = await attempt(() => api("POST", path, body), done);
  if (out && out.started_s) state.jobSeen = out.started_s;
  return out;
}

async function attempt(fn, done) {
  try {
    const out = await fn();
    if (done) say(done);
    return out;
  } catch (e) {
    say(e.message, "error");
    return null;
  }
}

// pages --------------------------------------------------------------------------------------
const PAGES = ["live", "run", "profile", "gestures", "calibration", "rom", "gait"];

function showPage() {
  const page = PAGES.includes(location.hash.slice(1)) ? location.hash.slice(1) : "live";
  for (const p of PAGES) {
    $("#page-" + p).hidden = p !== page;
    const link = document.querySelector(`nav a[data-page="${p}"]`);
    if (p === page) link.setAttribute("aria-current", "page"); else link.removeAttribute("aria-current");
  }
  document.title = $("#page-" + page).dataset.title + " - wisp-hmi workbench";
  if (page === "profile") loadProfiles();
  if (page === "run") loadRunProfiles();
  if (page === "gestures") loadTakes();
  if (page === "calibration") loadCalibration();
  if (page === "rom") loadRom();
  if (page === "gait") loadGait();
  if (page === "live") resizePlots();
}

// live view ----------------------------------------------------------------------------------
const KEEP_POINTS = 300;
const series = { t: [], rate: [[], [], []], angle: [[], [], []], names: ["about Z", "about Y", "about X"], sensor: null };

function makePlot(target, label, data) {
  const names = series.names;
  const colours = ["#0b4f9c", "#a00000", "#0a5a24"];
  const dashes = [[], [6, 4], [2, 3]];
  return new uPlot({
    width: 520, height: 220, title: "",
    scales: { x: { time: false } },
    axes: [{ label: "stream time (s)" }, { label }],
    series: [{ label: "t (s)" }, ...names.map((n, i) => ({ label: n, stroke: colours[i], dash: dashes[i], width: 2 }))],
  }, data, target);
}

function resizePlots() {
  if (!state.plots.rate && window.uPlot) {
    state.plots.rate = makePlot($("#plot-rate"), "deg/s", [series.t, ...series.rate]);
    state.plots.angle = makePlot($("#plot-angle"), "deg", [series.t, ...series.angle]);
  }
}

function addSamples(samples) {
  if (!samples.length) return;
  for (const s of samples) {
    if (series.sensor === null) series.sensor = s.sensor;
    if (s.sensor !== series.sensor) continue;
    series.names = s.angle_names;
    series.t.push(s.t_s);
    for (let i = 0; i < 3; i++) { series.rate[i].push(s.rates_dps[i]); series.angle[i].push(s.angles_deg[i]); }
  }
  while (series.t.length > KEEP_POINTS) {
    series.t.shift();
    for (let i = 0; i < 3; i++) { series.rate[i].shift(); series.angle[i].shift(); }
  }
  if (state.plots.rate && !$("#page-live").hidden) {
    state.plots.rate.setData([series.t, ...series.rate]);
    state.plots.angle.setData([series.t, ...series.angle]);
  }
}

const KIND_WORDS = { recognised: "recognised", action: "fired", rejected: "not acted on", confirm: "waiting to confirm",
  mode: "mode", safety: "safety", status: "status" };

function describe(e) {
  const t = (e.t_s || 0).toFixed(2) + " s";
  if (e.kind === "recognised") return `${t}: ${e.gesture} (confidence ${(e.confidence || 0).toFixed(2)})`;
  if (e.kind === "action") return `${t}: ${e.gesture} -> ${e.action}` + (e.latency_ms != null ? ` (${e.latency_ms.toFixed(1)} ms)` : "");
  if (e.kind === "rejected") return `${t}: ${e.gesture || e.what || ""}: ${e.why}`;
  if (e.kind === "mode") return `${t}: ${e.mode} (${e.why || ""})`;
  if (e.kind === "confirm") return `${t}: ${e.gesture} -> ${e.action}? ${e.why || ""}`;
  return `${t}: ${e.what || ""} ${e.why || ""}`;
}

function addEvents(events) {
  const list = $("#timeline");
  for (const e of events) {
    list.prepend(el("li", {}, el("span", { class: "kind", text: KIND_WORDS[e.kind] || e.kind }), describe(e)));
  }
  while (list.children.length > 200) list.lastChild.remove();
}

function showStatus(status) {
  state.status = status;
  $("#who").textContent = `user ${status.user}, version ${status.version}`;
  const live = status.live;
  const running = live.running;
  $("#live-empty").hidden = running;
  $("#mode").textContent = running
    ? `running: ${live.mode || "starting"}${live.waiting_for_neutral ? " (hold still: capturing the neutral pose)" : ""}; held: ${live.held && live.held.length ? live.held.join(", ") : "nothing"}`
    : "not running" + (live.ended ? ` (${live.ended})` : "");
  $("#pause").disabled = !running;
  $("#resume").disabled = !running;
  $("#estop").disabled = !running;
  $("#run-start").disabled = running;
  $("#run-stop").disabled = !running;
  $("#run-state").textContent = running ? `running ${live.request.profile} on ${live.request.source}, output ${live.request.output}` : (live.ended || "");
  const body = $("#sensors tbody");
  body.replaceChildren(...(live.sensors || []).map((s) => el("tr", {},
    el("td", { text: String(s.id) }), el("td", { text: s.rate_hz.toFixed(1) }), el("td", { text: s.loss_pct.toFixed(2) }),
    el("td", { text: s.battery_percent != null ? `${s.battery_percent} %` : s.battery_v == null ? "-" : `${s.battery_v.toFixed(2)} V` }),
    el("td", { text: s.silent_s > 0.5 ? `silent for ${s.silent_s.toFixed(1)} s` : "receiving" }))));
  if (live.output_lines) {
    $("#dryrun").replaceChildren(...live.output_lines.slice().reverse().map((l) => el("li", { text: l })));
  }
  const trial = status.trial;
  $("#trialbar").hidden = !trial;
  if (trial) $("#trialtext").textContent = `${trial.name} runs on trial: it reverts in ${Math.ceil(trial.remaining_s)} s unless you keep it.`;
  if (!trial && state.trialShown && status.trial_last) {
    say(status.trial_last);
    if (state.profile) openProfile(state.profile.name);
  }
  state.trialShown = !!trial;
  showJob(status.jobs);
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onmessage = (m) => {
    const data = JSON.parse(m.data);
    showStatus(data.status);
    addEvents(data.events);
    addSamples(data.samples);
  };
  ws.onclose = () => setTimeout(connect, 1000);
}

// run ----------------------------------------------------------------------------------------
async function loadRunProfiles() {
  const data = await attempt(() => api("GET", "/api/profiles"));
  if (!data) return;
  const pick = $("#run-profile");
  const chosen = pick.value;
  pick.replaceChildren(...data.profiles.map((p) => el("option", { value: p.name, text: p.name + (p.editable ? "" : " (example)") })));
  if (chosen) pick.value = chosen;
}

// profile ------------------------------------------------------------------------------------
async function loadProfiles() {
  const data = await attempt(() => api("GET", "/api/profiles"));
  if (!data) return;
  const pick = $("#profile-pick");
  const chosen = pick.value || (state.profile && state.profile.name);
  pick.replaceChildren(...data.profiles.map((p) => el("option", { value: p.name, text: p.name + (p.editable ? "" : " (example)") })));
  if (chosen) pick.value = chosen;
  if (!state.schema) state.schema = await attempt(() => api("GET", "/api/schema"));
}

async function openProfile(name) {
  const data = await attempt(() => api("GET", "/api/profiles/" + encodeURIComponent(name)));
  if (!data) return;
  state.profile = data;
  state.draft = { changes: {}, bindings: null };
  $("#profile-pick").value = name;
  $("#profile-copy").hidden = data.editable;
  $("#profile-editor").hidden = !data.editable;
  if (!data.editable) { $("#copy-name").value = "my-" + name; return; }
  $("#profile-notes").textContent = data.problem
    ? `This profile fails a check now: ${data.problem}. Change it here to mend it.` : data.notes.join("; ");
  const models = await attempt(() => api("GET", "/api/models"));
  state.models = models ? models.models : [];
  const current = data.profile.model.path;
  const known = state.models.some((m) => m.path === current);
  $("#profile-model").replaceChildren(...(known ? [] : [el("option", { value: current, text: `${current} (not found)` })]),
    ...state.models.map((m) => el("option", { value: m.path, text: `${m.path}: ${m.labels.join(", ")}`, selected: m.path === current })));
  renderBindings(data.profile.bindings, data.labels);
  renderSliders(data.profile);
  $("#preview").className = "preview";
  $("#preview").textContent = "";
  await loadHistory();
  const editor = $("#profile-editor");
  editor.dataset.loads = String((parseInt(editor.dataset.loads || "0", 10)) + 1);
}

const BINDING_FIELDS = ["gesture", "action", "key", "button", "min_confidence", "confirm"];

function renderBindings(bindings, labels) {
  const body = $("#bindings tbody");
  const actions = state.schema.actions;
  const buttons = state.schema.buttons;
  body.replaceChildren(...bindings.map((b, i) => {
    const n = i + 1;
    const changed = () => { state.draft.bindings = readBindings(); schedulePreview(); };
    const gestureChoices = labels.includes(b.gesture) || !b.gesture ? labels : [b.gesture, ...labels];
    const keyValue = b.action === "text" ? b.text : b.action === "chord" ? (b.keys || []).join(" ") : b.key;
    return el("tr", { "data-index": i },
      el("td", {}, el("select", { "aria-label": `Binding ${n}: gesture`, "data-f": "gesture", onchange: changed },
        ...gestureChoices.map((g) => el("option", { value: g, text: g, selected: g === b.gesture })))),
      el("td", {}, el("select", { "aria-label": `Binding ${n}: action`, "data-f": "action", onchange: changed },
        ...actions.map((a) => el("option", { value: a, text: a, selected: a === b.action })))),
      el("td", {}, el("input", { "aria-label": `Binding ${n}: key or text`, "data-f": "key", value: keyValue || "", oninput: changed })),
      el("td", {}, el("select", { "aria-label": `Binding ${n}: button`, "data-f": "button", onchange: changed },
        ...buttons.map((x) => el("option", { value: x, text: x, selected: x === b.button })))),
      el("td", {}, el("input", { "aria-label": `Binding ${n}: minimum confidence`, "data-f": "min_confidence", type: "number",
        min: "0", max: "1", step: "0.05", value: String(b.min_confidence), oninput: changed })),
      el("td", {}, el("input", { "aria-label": `Binding ${n}: confirm with the confirming gesture`, "data-f": "confirm", type: "checkbox",
        checked: !!b.confirm, onchange: changed })),
      el("td", {}, el("button", { type: "button", "aria-label": `Remove binding ${n}`, text: "Remove",
        onclick: () => { const all = readBindings(); all.splice(i, 1); state.draft.bindings = all; renderBindings(all, labels); } })));
  }));
  state.labels = labels;
}

function readBindings() {
  return [...$("#bindings tbody").children].map((row) => {
    const get = (f) => row.querySelector(`[data-f="${f}"]`);
    const action = get("action").value;
    const out = { gesture: get("gesture").value, action, min_confidence: parseFloat(get("min_confidence").value),
      confirm: get("confirm").checked };
    const key = get("key").value.trim();
    if (action === "text") out.text = key;
    else if (action === "chord") out.keys = key.split(/\s+/).filter(Boolean);
    else if (key) out.key = key;
    if (action === "click" || action === "double_click" || action === "drag" || action === "drag_toggle") out.button = get("button").value;
    return out;
  });
}

const SLIDER_SECTIONS = ["pointer", "sensitivity", "safety"];

function renderSliders(profile) {
  const box = $("#sliders");
  box.replaceChildren();
  for (const section of SLIDER_SECTIONS) {
    const fields = state.schema.sections[section];
    box.append(el("h4", { text: `[${section}]`, style: "grid-column: 1 / -1; margin: 12px 0 0" }));
    for (const [name, f] of Object.entries(fields)) {
      if ((f.kind !== "float" && f.kind !== "int") || f.low === null || name === "sensor") continue;
      const id = `s-${section}-${name}`;
      const value = profile[section][name];
      const dotted = `${section}.${name}`;
      const step = f.kind === "int" ? 1 : niceStep(f.low, f.high);
      const unit = f.unit ? ` (${f.unit})` : "";
      const number = el("input", { type: "number", id: id + "-n", min: f.low, max: f.high, step, value: String(value),
        "aria-label": `${name}${unit}, exact value` });
      const slider = el("input", { type: "range", id, min: f.low, max: f.high, step, value: String(value),
        "aria-describedby": id + "-h", "aria-valuetext": `${value}${f.unit ? " " + f.unit : ""}` });
      const update = (v) => {
        const parsed = f.kind === "int" ? parseInt(v, 10) : parseFloat(v);
        if (Number.isNaN(parsed)) return;
        slider.value = String(parsed); number.value = String(parsed);
        slider.setAttribute("aria-valuetext", `${parsed}${f.unit ? " " + f.unit : ""}`);
        state.draft.changes[dotted] = parsed;
        schedulePreview();
      };
      slider.addEventListener("input", () => update(slider.value));
      number.addEventListener("change", () => update(number.value));
      box.append(el("label", { for: id, text: `${name}${unit}` }), slider, number,
        el("p", { class: "help", id: id + "-h", text: `${f.help} (${f.low} to ${f.high})` }));
    }
  }
}

let previewTimer = null;
function schedulePreview() {
  clearTimeout(previewTimer);
  previewTimer = setTimeout(preview, 250);
}

async function preview() {
  const p = state.profile;
  const out = $("#preview");
  try {
    const data = await api("POST", `/api/profiles/${encodeURIComponent(p.name)}/preview`, { changes: draftChanges() });
    out.className = data.ok ? "preview fine" : "preview refused";
    out.textContent = data.ok ? data.notes.join("; ") : data.refusal;
  } catch (e) {
    out.className = "preview refused";
    out.textContent = e.message;
  }
}

function niceStep(low, high) {
  const span = high - low;
  return span <= 1 ? 0.01 : span <= 10 ? 0.05 : span <= 100 ? 0.5 : span <= 1000 ? 5 : 10;
}

function draftChanges() {
  const changes = { ...state.draft.changes };
  if (state.draft.bindings) changes.bindings = state.draft.bindings;
  return changes;
}

async function applyOnTrial() {
  const p = state.profile;
  const changes = draftChanges();
  if (!Object.keys(changes).length) { say("nothing changed yet: move a slider or edit a binding first", "error"); return; }
  const out = await attempt(() => api("POST", `/api/profiles/${encodeURIComponent(p.name)}/trial`,
    { version: p.version, changes, trial_s: state.status ? state.status.trial_s : 30 }));
  if (!out) return;
  say(`${p.name} runs on trial: keep it before the countdown ends, or it goes back`);
  await openProfile(p.name);
  const status = await attempt(() => api("GET", "/api/status"));
  if (status) showStatus(status);
  $("#trialkeep").focus();
}

async function loadHistory() {
  const p = state.profile;
  const data = await attempt(() => api("GET", `/api/profiles/${encodeURIComponent(p.name)}/history`));
  if (!data) return;
  $("#history tbody").replaceChildren(...data.history.map((h, i) => el("tr", {},
    el("td", { text: String(h.id) + (i === 0 ? " (in force)" : "") }),
    el("td", { text: new Date(h.saved_s * 1000).toLocaleString() }),
    el("td", { text: h.why }),
    el("td", {}, el("button", { type: "button", text: "Diff", "aria-label": `Diff: changes from version ${h.id} to now`,
      onclick: () => showDiff(h.id) })),
    el("td", {}, i === 0 ? "" : el("button", { type: "button", text: "Roll back", "aria-label": `Roll back to version ${h.id}`,
      onclick: () => rollback(h.id) })))));
}

async function showDiff(id) {
  const p = state.profile;
  const data = await attempt(() => api("GET", `/api/profiles/${encodeURIComponent(p.name)}/diff/${id}`));
  if (data) $("#diff").textContent = `From version ${id} to the profile now:\n` + data.diff.join("\n");
}

async function rollback(id) {
  const p = state.profile;
  const out = await attempt(() => api("POST", `/api/profiles/${encodeURIComponent(p.name)}/rollback`, { id, version: p.version }),
    `${p.name} is back to version ${id}`);
  if (out) openProfile(p.name);
}

async function exportBundle() {
  const p = state.profile;
  const data = await attempt(() => api("GET", `/api/profiles/${encodeURIComponent(p.name)}/export`));
  if (!data) return;
  const link = el("a", { href: URL.createObjectURL(new Blob([JSON.stringify(data, null, 1)], { type: "application/json" })),
    download: `${p.name}.wisp-profile.json` });
  document.body.append(link);
  link.click();
  link.remove();
  say(`exported ${p.name} with ${data.history.length} saved versions`);
}

async function importBundle() {
  const file = $("#import-file").files[0];
  if (!file) { say("choose a bundle file first", "error"); return; }
  let bundle;
  try { bundle = JSON.parse(await file.text()); } catch (e) { say("that file is not JSON: choose a bundle exported from this page", "error"); return; }
  const name = $("#import-name").value.trim();
  const out = await attempt(() => api("POST", "/api/profiles/import", { bundle, as: name }), `imported as ${name}`);
  if (out) { await loadProfiles(); openProfile(name); }
}

// gestures -----------------------------------------------------------------------------------
function trace(values) {
  const max = Math.max(1, ...values);
  const points = values.map((v, i) => `${(i / Math.max(1, values.length - 1)) * 180},${40 - (v / max) * 38}`).join(" ");
  const svg = document.createElementNS("http://www.w3.org/2000/svg", "svg");
  svg.setAttribute("class", "trace");
  svg.setAttribute("viewBox", "0 0 180 40");
  svg.setAttribute("role", "img");
  svg.setAttribute("aria-label", `angular rate, peak ${max.toFixed(0)} deg/s`);
  const line = document.createElementNS("http://www.w3.org/2000/svg", "polyline");
  line.setAttribute("points", points);
  svg.append(line);
  return svg;
}

async function loadTakes() {
  const data = await attempt(() => api("GET", "/api/gestures/takes"));
  if (!data) return;
  $("#takes tbody").replaceChildren(...data.takes.map((t) => {
    const relabel = el("input", { "aria-label": `New label for ${t.label} ${t.file}`, value: t.label, size: 10 });
    return el("tr", {},
      el("td", { text: t.label }), el("td", { text: `${t.file} (${t.seconds} s)` }), el("td", {}, trace(t.trace)),
      el("td", { text: t.problems.length ? t.problems.join("; ") : "good" }),
      el("td", {}, relabel, el("button", { type: "button", text: "Relabel", "aria-label": `Relabel ${t.label} ${t.file}`,
        onclick: () => takeOp("relabel", { label: t.label, file: t.file, to: relabel.value.trim() }) })),
      el("td", {}, t.label === "rest" ? "-" : el("button", { type: "button", text: "Redo", "aria-label": `Redo ${t.label} ${t.file}`,
        onclick: () => startJob("/api/gestures/takes/redo", { label: t.label, file: t.file, simulate: $("#rec-simulate").checked,
          fast: $("#rec-fast").checked, source: $("#rec-source").value.trim() }, `recording ${t.label} again: follow the prompt`) })),
      el("td", {}, el("button", { type: "button", text: "Delete", "aria-label": `Delete ${t.label} ${t.file}`,
        onclick: () => takeOp("delete", { label: t.label, file: t.file }) })));
  }));
}

async function takeOp(op, body) {
  const out = await attempt(() => api("POST", `/api/gestures/takes/${op}`, body), op === "delete" ? "take deleted (kept in .deleted)" : "take relabelled");
  if (out) loadTakes();
}

const JOB_DONE = { record: "recording done: the takes are listed on the Gestures page",
  "range of motion": "range of motion measured: the session is listed", gait: "walk analysed and stored" };

function showJob(job) {
  $("#jobpanel").hidden = !job;
  if (!job) return;
  $("#jobtitle").textContent = `${job.kind}: ${job.running ? "running" : job.error ? "stopped" : "done"}`;
  $("#joblines").textContent = job.lines.join("\n");
  const last = job.lines.length ? job.lines[job.lines.length - 1] : "";
  if (job.kind === "record") $("#prompt").textContent = job.running ? last : (job.error ? "" : "recording done");
  if (job.kind === "range of motion") $("#rom-prompt").textContent = job.running ? last : (job.error ? "" : "session done");
  if (job.kind === "train") {
    const m = [...job.lines].reverse().map((l) => /training:\s+(\d+) %/.exec(l)).find(Boolean);
    $("#train-progress").value = job.running ? (m ? parseInt(m[1], 10) : 0) : (job.result ? 100 : 0);
  }
  for (const id of ["#rec-start", "#train", "#rom-start", "#gait-start", "#cal-report"]) $(id).disabled = job.running;
  for (const b of document.querySelectorAll(".cal-run")) b.disabled = job.running;
  $("#cancel").disabled = !job.running;
  if (job.running) state.jobSeen = job.started_s;
  if (!job.running && job.ended_s && state.lastJobEnd !== job.ended_s) {
    state.lastJobEnd = job.ended_s;
    if (state.jobSeen !== job.started_s) return;  // ended before this page opened: shown, not announced
    if (job.error) say(`${job.kind}: ${job.error}`, "error");
    else if (job.kind === "train") say(`trained ${job.result.model_name}: choose it as a profile's model on the Profile page`);
    else say(JOB_DONE[job.kind] || `${job.kind} done`);
    if (job.kind === "record") loadTakes();
    if (job.kind === "train" && job.result) showEvaluation(job.result);
    if (job.kind.startsWith("calibrate")) loadCalibration();
    if (job.kind === "range of motion") loadRom();
    if (job.kind === "gait") loadGait();
  }
}

// calibration --------------------------------------------------------------------------------
function figure(path, caption) {
  return el("figure", {}, el("img", { src: "/api/files/" + path, alt: caption }), el("figcaption", { text: caption }));
}

async function loadCalibration() {
  const sensor = parseInt($("#cal-sensor").value, 10);
  const data = await attempt(() => api("GET", `/api/calibration/${sensor}`));
  if (!data) return;
  const cov = $("#cal-coverage");
  cov.replaceChildren();
  for (const row of document.querySelectorAll("#cal-steps tbody tr")) {
    const step = row.dataset.step;
    const sec = data.sections[step] || { present: false };
    const put = (cls, text) => { row.querySelector("." + cls).textContent = text; };
    put("fit", sec.present ? sec.model : "not calibrated yet");
    put("res", sec.present ? `${fmt(sec.residual_rms)} ${sec.unit}` : "-");
    put("lim", sec.present ? `${fmt(sec.limit)} ${sec.unit}` : "-");
    put("verdict", sec.present ? (sec.within_limit ? "within its limit" : "past its limit") : "-");
    if (sec.present && sec.coverage) cov.append(coverageTable(step, sec.coverage));
  }
  if (!cov.children.length) cov.append(el("p", { class: "hint", text: "Calibrate a step to see what its recording covered." }));
  $("#cal-plots").replaceChildren(...data.plots.map((p) => figure(p, p.split("/").pop().replace(".png", "").replaceAll("_", " "))));
}

function fmt(v) { return Math.abs(v) >= 0.1 ? v.toFixed(3) : v.toPrecision(3); }

function coverageTable(step, coverage) {
  const dirs = step === "accel" ? coverage.nearest_pose_deg : coverage;
  const what = step === "accel"
    ? `Accelerometer: ${coverage.n_poses} still poses; how close a pose came to each axis pointing up or down`
    : "Magnetometer: how close each axis came to magnetic north";
  const ok = (deg) => (deg <= 10 ? "covered" : "not covered: turn that axis further");
  return el("table", { class: "grid" }, el("caption", { text: what }),
    el("thead", {}, el("tr", {}, ...["axis", "nearest (deg)", "verdict"].map((h) => el("th", { scope: "col", text: h })))),
    el("tbody", {}, ...Object.entries(dirs || {}).map(([axis, deg]) => el("tr", {}, el("td", { text: axis }),
      el("td", { text: deg.toFixed(1) }), el("td", { text: ok(deg) })))));
}

function calibrate(step) {
  const sensor = parseInt($("#cal-sensor").value, 10);
  const simulate = $("#cal-simulate").checked;
  const body = { simulate };
  if (!simulate && step === "gyro") body.runs = $("#cal-rec-gyro").value.split(";").map((p) => p.trim().split(/\s+/)).filter((p) => p.length === 2);
  else if (!simulate && step === "mag" && $("#cal-live-mag").value.trim()) {
    body.source = $("#cal-live-mag").value.trim();
    body.seconds = parseFloat($("#cal-live-s").value) || 90;
  } else if (!simulate && step !== "report") body.recording = $(`#cal-rec-${step}`).value.trim();
  startJob(`/api/calibration/${sensor}/${step}`, body, step === "report" ? "making the report" : `calibrating: ${step}`);
}

// range of motion ----------------------------------------------------------------------------
async function loadRom() {
  const data = await attempt(() => api("GET", "/api/rom"));
  if (!data) return;
  const range = (a) => (a ? `${a.name} ${a.comfortable_min_deg} to ${a.comfortable_max_deg}` : "-");
  $("#rom-sessions tbody").replaceChildren(...data.sessions.map((s, i) => el("tr", {},
    el("td", { text: s.date || s.file }), el("td", { text: s.site }), el("td", { text: s.complete ? "yes" : "partial" }),
    el("td", { text: range(s.axes[0]) }), el("td", { text: range(s.axes[1]) }), el("td", { text: range(s.axes[2]) }),
    el("td", {}, s.plot ? el("button", { type: "button", text: "Show", "aria-label": `Show the plot of session ${i + 1}`,
      onclick: () => showRomPlots(data.sessions, i) }) : "-"))));
  showRomPlots(data.sessions, 0);
}

function showRomPlots(sessions, i) {
  // the chosen session beside the one before it
  const shown = sessions.slice(i, i + 2).filter((s) => s.plot);
  $("#rom-plots").replaceChildren(...shown.map((s, k) => figure(s.plot, `${k === 0 ? "Session" : "The session before"}: ${s.site}, ${s.date}`)));
}

// gait ---------------------------------------------------------------------------------------
async function loadGait() {
  const data = await attempt(() => api("GET", "/api/gait"));
  if (!data) return;
  const s = data.sessions;
  $("#gait-sessions tbody").replaceChildren(...s.map((g) => el("tr", {},
    el("td", { text: g.date }), el("td", { text: g.site }), el("td", { text: String(g.strides) }),
    el("td", { text: g.cadence_steps_per_min.toFixed(1) }), el("td", { text: g.stride_time_s.toFixed(3) }),
    el("td", { text: g.stride_time_sd_s.toFixed(3) }), el("td", { text: g.stance_percent.toFixed(1) }))));
  const x = s.map((_, i) => i + 1);
  const opts = (label, names) => ({ width: 520, height: 220, scales: { x: { time: false } },
    axes: [{ label: "session", incrs: [1] }, { label }],
    series: [{ label: "session" }, ...names.map((n, i) => ({ label: n, stroke: ["#0b4f9c", "#a00000", "#a00000"][i],
      dash: [[], [6, 4], [6, 4]][i], width: 2, points: { show: true, size: 7 } }))] });
  for (const key of ["cadence", "stride"]) if (state.plots[key]) { state.plots[key].destroy(); delete state.plots[key]; }
  if (!s.length || !window.uPlot) return;
  state.plots.cadence = new uPlot(opts("steps/min", ["cadence"]), [x, s.map((g) => g.cadence_steps_per_min)], $("#plot-cadence"));
  state.plots.stride = new uPlot(opts("s", ["stride time", "+1 sd", "-1 sd"]),
    [x, s.map((g) => g.stride_time_s), s.map((g) => g.stride_time_s + g.stride_time_sd_s), s.map((g) => g.stride_time_s - g.stride_time_sd_s)],
    $("#plot-stride"));
}

function showEvaluation(result) {
  const ev = result.evaluation || {};
  const box = $("#evaluation");
  box.replaceChildren(el("p", { text: `Model ${result.model_name}: accuracy on the takes it was trained on ${((ev.accuracy || 0) * 100).toFixed(1)} % (how it will do on new movements: hmi evaluate --cross-validate)` }));
  if (ev.labels) {
    const head = el("tr", {}, el("th", { scope: "col", text: "recorded \\ recognised" }), ...ev.labels.map((l) => el("th", { scope: "col", text: l })));
    const rows = ev.confusion.map((r, i) => el("tr", {}, el("th", { scope: "row", text: ev.labels[i] }), ...r.map((n) => el("td", { text: String(n) }))));
    box.append(el("table", { class: "grid" }, el("caption", { text: "Confusion matrix (takes)" }), el("thead", {}, head), el("tbody", {}, ...rows)));
    box.append(el("table", { class: "grid" }, el("caption", { text: "Per gesture" }),
      el("thead", {}, el("tr", {}, ...["gesture", "precision", "recall", "takes"].map((h) => el("th", { scope: "col", text: h })))),
      el("tbody", {}, ...Object.entries(ev.per_class).map(([l, c]) => el("tr", {}, el("td", { text: l }),
        el("td", { text: c.precision.toFixed(2) }), el("td", { text: c.recall.toFixed(2) }), el("td", { text: String(c.takes) }))))));
    const wrong = ev.wrong_takes || [];
    box.append(el("p", { text: wrong.length ? `${wrong.length} takes recognised wrongly:` : "Every take recognised as recorded." }));
    if (wrong.length) box.append(el("ul", {}, ...wrong.map((w) => el("li", { text: `${w.file}: recorded ${w.label}, recognised ${w.predicted} (${w.confidence})` }))));
    if (ev.rest_recordings_s !== undefined) {
      box.append(el("p", { text: `False triggers in the rest recordings: ${ev.rest_recordings_false_triggers} in ${ev.rest_recordings_s.toFixed(0)} s` }));
    }
    box.append(el("p", { class: "hint", text: "Choose the model for a profile on the Profile page, then try it on the Run page with dry-run output." }));
  }
}

// wiring -------------------------------------------------------------------------------------
function wire() {
  window.addEventListener("hashchange", () => { showPage(); $("#main").focus(); });
  $("#pause").onclick = () => attempt(() => api("POST", "/api/pause"), "paused");
  $("#resume").onclick = () => attempt(() => api("POST", "/api/resume"), "resumed");
  $("#estop").onclick = () => attempt(() => api("POST", "/api/emergency-stop"), "stopped: everything released");
  $("#runform").onsubmit = (e) => {
    e.preventDefault();
    attempt(() => api("POST", "/api/run/start", { profile: $("#run-profile").value, source: $("#run-source").value.trim(),
      output: $("#run-output").value }), "started");
  };
  $("#run-stop").onclick = () => attempt(() => api("POST", "/api/run/stop"), "stopped");
  $("#profile-open").onclick = () => openProfile($("#profile-pick").value);
  $("#copy-do").onclick = async () => {
    const name = $("#copy-name").value.trim();
    const out = await attempt(() => api("POST", `/api/profiles/${encodeURIComponent(state.profile.name)}/copy`, { as: name }), `copied as ${name}`);
    if (out) { await loadProfiles(); openProfile(name); }
  };
  $("#binding-add").onclick = () => {
    const all = readBindings();
    all.push({ gesture: state.labels[0] || "", action: "key", key: "space", min_confidence: 0.7, confirm: false });
    state.draft.bindings = all;
    renderBindings(all, state.labels);
    $("#bindings tbody").lastChild.querySelector("select").focus();
  };
  $("#profile-trial").onclick = applyOnTrial;
  $("#profile-model").onchange = () => {
    const chosen = $("#profile-model").value;
    state.draft.changes["model.path"] = chosen;
    const model = state.models.find((m) => m.path === chosen);
    const all = readBindings();
    renderBindings(all, model ? model.labels : state.labels);
    state.draft.bindings = all;
  };
  $("#profile-reset").onclick = () => openProfile(state.profile.name);
  $("#trialkeep").onclick = async () => { await attempt(() => api("POST", "/api/trial/keep"), "the change is kept"); if (state.profile) openProfile(state.profile.name); };
  $("#trialrevert").onclick = async () => { await attempt(() => api("POST", "/api/trial/revert"), "reverted"); if (state.profile) openProfile(state.profile.name); };
  $("#export").onclick = exportBundle;
  $("#import-do").onclick = importBundle;
  $("#recordform").onsubmit = (e) => {
    e.preventDefault();
    startJob("/api/gestures/record", { gestures: $("#rec-gestures").value, takes: parseInt($("#rec-takes").value, 10),
      simulate: $("#rec-simulate").checked, fast: $("#rec-fast").checked, source: $("#rec-source").value.trim() }, "recording: follow the prompts");
  };
  $("#train").onclick = () => startJob("/api/gestures/train", { epochs: parseInt($("#train-epochs").value, 10) || null,
                                                               repeats: { yes: true, no: false }[$("#train-repeats").value] ?? null },
    "training started");
  $("#cancel").onclick = () => attempt(() => api("POST", "/api/jobs/cancel"), "cancelled");
  $("#cal-show").onclick = loadCalibration;
  for (const b of document.querySelectorAll(".cal-run")) b.onclick = () => calibrate(b.dataset.step);
  $("#cal-report").onclick = () => calibrate("report");
  $("#romform").onsubmit = (e) => {
    e.preventDefault();
    startJob("/api/rom", { sensor: parseInt($("#rom-sensor").value, 10), site: $("#rom-site").value,
      simulate: $("#rom-simulate").checked, fast: $("#rom-fast").checked, source: $("#rom-source").value.trim(),
      seed: parseInt($("#rom-seed").value, 10) || 1 },
    "the session starts: follow the prompts");
  };
  $("#gaitform").onsubmit = (e) => {
    e.preventDefault();
    startJob("/api/gait", { site: $("#gait-site").value, simulate: $("#gait-simulate").checked,
      recording: $("#gait-rec").value.trim(), cal: $("#gait-cal").value.trim(), seed: parseInt($("#gait-seed").value, 10) || 1 },
    "analysing the walk");
  };
}

wire();
showPage();
api("GET", "/api/status").then(showStatus).catch((e) => say(e.message, "error"));
connect();
