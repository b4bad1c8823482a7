// The sprayplan map page: upload trees, plan in the background, draw the routes in SVG.
// Plain JS, no libraries, nothing loaded from outside this server.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                 "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
// dash patterns that tell a drone's sorties apart (sortie 1 solid, then dashed, dotted...)
const DASHES = ["", "8 4", "2 3", "10 3 2 3", "4 4", "12 6"];
// fleet controls: input id -> API field
const FLEET_INPUTS = { drones: "drones", speed: "speed", "spray-time": "spray_time",
  endurance: "endurance", reserve: "reserve", tank: "tank", dose: "dose", "swap-time": "swap_time",
  "flow-rate": "flow_rate", "climb-speed": "climb_speed", "descent-speed": "descent_speed" };
// empty means null (unlimited, or none) for these; for the others it means "not given"
const NULLABLE = new Set(["endurance", "tank", "climb_speed", "descent_speed"]);
// the header every request that changes something carries (the server's cross-site guard)
const WRITE_HEADERS = { "X-Sprayplan": "1" };
// below this share of the battery left at landing, a sortie gets a warning
const SAFETY_SHARE = 0.1;
// the roles a geo CSV's columns can take (see sprayplan.io.geo_targets)
const ROLES = [["lat", "latitude"], ["lon", "longitude"], ["x", "easting"], ["y", "northing"],
  ["alt", "crown altitude (m)"], ["ground_alt", "ground altitude (m)"], ["height", "tree height (m)"],
  ["id", "tree id"], ["spray_time", "spray time (s)"]];
const GUESS = { lat: /^lat/i, lon: /^(lon|lng)/i, x: /^(x|east)/i, y: /^(y|north)/i,
  alt: /^(alt|z$|crown)/i, ground_alt: /(ground|terrain|sol)/i, height: /(height|haut)/i,
  id: /^(id|tree|no|name|num)/i, spray_time: /spray/i };

const state = { mission: null, missionId: null, plan: null, job: null, source: null, poll: null,
                presets: {}, history: null, background: null, down: false, view: null };
const $ = (id) => document.getElementById(id);

function colour(k) {
  return k < PALETTE.length ? PALETTE[k] : `hsl(${(k * 137.508) % 360} 65% 45%)`;
}

function fmt(x, digits = 1) {
  return x === null || x === undefined || Number.isNaN(x) ? "–" : Number(x).toFixed(digits);
}

// seconds as a person says them: "42 s", "3 min 05 s", "1 h 02 min"
function dur(s) {
  if (s === null || s === undefined || Number.isNaN(s)) return "–";
  const t = Math.round(Number(s));
  if (t < 60) return `${t} s`;
  if (t < 3600) return `${Math.floor(t / 60)} min ${String(t % 60).padStart(2, "0")} s`;
  return `${Math.floor(t / 3600)} h ${String(Math.floor((t % 3600) / 60)).padStart(2, "0")} min`;
}

function droneLabel(k) {
  return `Drone ${k + 1}`;
}

function when(epoch) {
  return new Date(epoch * 1000).toLocaleString([], { dateStyle: "short", timeStyle: "short" });
}

// errors next to what caused them ------------------------------------------------------
function showError(where, msg) {
  const el = $(where);
  el.textContent = msg || "";
  el.hidden = !msg;
}

function clearErrors() {
  for (const el of document.querySelectorAll(".err")) { el.textContent = ""; el.hidden = true; }
  showError("error", "");
}

class Unreachable extends Error {}

function serverDown(down) {
  if (state.down === down) return;
  state.down = down;
  const s = $("server-status");
  s.classList.toggle("down", down);
  if (down) { s.dataset.was = s.textContent; s.textContent = "server unreachable, retrying…"; }
  else s.textContent = s.dataset.was || "";
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// fetch with the server's words on error; reads are retried while the server is away
async function api(path, options = {}) {
  const method = (options.method || "GET").toUpperCase();
  const headers = { ...(options.headers || {}), ...(method === "GET" ? {} : WRITE_HEADERS) };
  let res;
  for (let attempt = 0; ; attempt++) {
    try {
      res = await fetch(path, { ...options, headers });
      serverDown(false);
      break;
    } catch (e) {
      serverDown(true);
      if (method !== "GET" || attempt >= 30) {
        waitForServer();
        throw new Unreachable("server unreachable, retrying; try again when it is back");
      }
      await sleep(2000);
    }
  }
  const text = await res.text();
  let body = null;
  let json = true;
  try { body = text ? JSON.parse(text) : null; } catch (e) { body = { detail: text }; json = false; }
  if (!res.ok) {
    let detail = body && body.detail ? body.detail : "";
    if (typeof detail !== "string") detail = JSON.stringify(detail);
    // keep what the server said, whatever its form (a proxy's page, a bare 500)
    if (!json || !detail) detail = `the server answered ${res.status} ${res.statusText}` +
      (detail ? `: ${detail.slice(0, 300)}` : "");
    throw new Error(detail);
  }
  return body;
}

async function waitForServer() {
  if (state.waiting) return;
  state.waiting = true;
  while (state.down) {
    try { await fetch("/api/health"); serverDown(false); } catch (e) { await sleep(2000); }
  }
  state.waiting = false;
}

function jsonSend(path, data, method = "POST") {
  return api(path, { method, headers: { "Content-Type": "application/json" },
                     body: JSON.stringify(data) });
}

// inputs ---------------------------------------------------------------------------------
function numberInput(id, { integer = false, optional = false } = {}) {
  const raw = $(id).value.trim();
  if (raw === "") return optional ? null : undefined;
  const v = Number(raw);
  if (!Number.isFinite(v) || (integer && !Number.isInteger(v))) {
    throw new Error(`${$(id).closest("label").firstChild.textContent.trim()}: '${raw}' is not a valid number`);
  }
  return v;
}

function dash(sortie) {
  return DASHES[sortie % DASHES.length];
}

// The fleet controls as API fields. onlyChanged: just those the user edited since the
// mission was loaded (so a job keeps each drone's own figures otherwise).
function fleetFields({ onlyChanged = false } = {}) {
  const out = {};
  for (const [id, key] of Object.entries(FLEET_INPUTS)) {
    if (onlyChanged && !$(id).dataset.changed) continue;
    const v = numberInput(id, { integer: key === "drones", optional: NULLABLE.has(key) });
    if (v !== undefined) out[key] = v;
  }
  if ($("preset").value && (!onlyChanged || $("preset").dataset.changed)) out.preset = $("preset").value;
  return out;
}

function markChanged(ev) {
  ev.target.dataset.changed = "1";
}

function choosePreset() {
  const p = state.presets[$("preset").value];
  $("preset-info").textContent = p ? `${p.description}.` : "";
  if (!p) return;
  // show the preset's figures; they are sent with the preset (and may be edited)
  const d = p.drone;
  const set = (id, v) => { $(id).value = v === undefined || v === null ? "" : v; $(id).dataset.changed = "1"; };
  set("speed", d.speed);
  set("endurance", d.endurance);
  set("tank", d.tank);
  set("swap-time", d.swap_time ?? 0);
  set("reserve", d.reserve ?? 0);
  if (d.flow_rate) set("flow-rate", d.flow_rate);
  if (d.climb_speed) set("climb-speed", d.climb_speed);
  if (d.descent_speed) set("descent-speed", d.descent_speed);
}

function solverFields() {
  const out = { method: $("method").value, seed: numberInput("seed", { integer: true }) ?? 0 };
  const tl = numberInput("time-limit");
  if (tl !== undefined) out.time_limit = tl;
  return out;
}

function fillUniform(id, values, mixed, empty = "") {
  const uniform = values.every((v) => v === values[0]);
  const v = uniform ? values[0] : null;
  $(id).value = v === null || v === undefined ? "" : v;
  $(id).placeholder = uniform ? empty : mixed;
}

// the controls show the mission's fleet (drone by drone figures: "per drone" when they differ)
function fillFleet(m) {
  const fleet = m.fleet || Array.from({ length: m.drones }, () => ({ speed: m.speed, endurance: m.endurance }));
  $("drones").value = m.drones;
  fillUniform("speed", fleet.map((d) => d.speed), "per drone");
  fillUniform("endurance", fleet.map((d) => d.endurance ?? null), "per drone", "unlimited");
  fillUniform("reserve", fleet.map((d) => d.reserve ?? 0), "per drone", "0");
  fillUniform("tank", fleet.map((d) => d.tank ?? null), "per drone", "unlimited");
  fillUniform("swap-time", fleet.map((d) => d.swap_time ?? 0), "per drone", "0");
  fillUniform("flow-rate", fleet.map((d) => d.flow_rate ?? null), "per drone", "from spray time");
  fillUniform("climb-speed", fleet.map((d) => d.climb_speed ?? null), "per drone", "cruise speed");
  fillUniform("descent-speed", fleet.map((d) => d.descent_speed ?? null), "per drone", "cruise speed");
  fillUniform("spray-time", m.spray_time, "per tree");
  fillUniform("dose", m.dose || m.targets.map(() => 0), "per tree", "0");
  const presets = new Set(fleet.map((d) => d.preset || ""));
  $("preset").value = presets.size === 1 ? [...presets][0] : "";
  $("preset-info").textContent = presets.size === 1 && state.presets[$("preset").value]
    ? `${state.presets[$("preset").value].description}.` : "";
  for (const id of ["preset", ...Object.keys(FLEET_INPUTS)]) delete $(id).dataset.changed;
}

function fleetText(m) {
  if (!m.fleet) return `${m.drones} drone(s)`;
  const names = new Set(m.fleet.map((d) => d.name || d.preset || "custom"));
  return names.size === 1 ? `${m.drones} × ${[...names][0]}` : `${m.drones} drones (mixed fleet)`;
}

// the column mapping of a CSV, offered once its header is read ------------------------
function splitHeader(line) {
  const delim = [",", ";", "\t"].reduce((a, d) => (line.split(d).length > line.split(a).length ? d : a), ",");
  return line.split(delim).map((c) => c.trim().replace(/^"|"$/g, "")).filter((c) => c);
}

async function readHeader() {
  const file = $("file").files[0];
  $("mapping").hidden = true;
  if (!file || !/\.(csv|tsv|txt)$/i.test(file.name)) return;
  const head = (await file.slice(0, 8192).text()).split(/\r?\n/).find((l) => l.trim() && !l.startsWith("#"));
  if (!head) return;
  const cols = splitHeader(head);
  const lower = cols.map((c) => c.toLowerCase());
  const has = (...names) => names.every((n) => lower.includes(n));
  if (has("x", "y", "z") || has("lat", "lon") || has("latitude", "longitude")) return;
  offerMapping(cols);
}

function offerMapping(cols) {
  $("mapping").hidden = false;
  $("mapping-head").textContent = `The file's columns: ${cols.join(", ")}. Say which column is which ` +
    "(positions as lat/lon, or x/y with a CRS; heights as crown altitude, or ground altitude plus tree height):";
  const box = $("mapping-fields");
  box.replaceChildren();
  const used = new Set();
  for (const [role, text] of ROLES) {
    const label = document.createElement("label");
    label.textContent = text;
    const sel = document.createElement("select");
    sel.dataset.role = role;
    sel.add(new Option("(none)", ""));
    for (const c of cols) sel.add(new Option(c, c));
    const guess = cols.find((c) => !used.has(c) && GUESS[role].test(c));
    if (guess) { sel.value = guess; used.add(guess); }
    sel.addEventListener("change", mappingToColumns);
    label.appendChild(sel);
    box.appendChild(label);
  }
  mappingToColumns();
}

function mappingToColumns() {
  const parts = [];
  for (const sel of $("mapping-fields").querySelectorAll("select")) {
    if (sel.value) parts.push(`${sel.dataset.role}=${sel.value}`);
  }
  $("columns").value = parts.join(",");
}

// missions -------------------------------------------------------------------------------
async function refreshMissionList(selected) {
  const { missions } = await api("/api/missions");
  const sel = $("mission-select");
  sel.replaceChildren(new Option("(choose)", ""));
  for (const m of missions) {
    sel.add(new Option(`#${m.id} ${m.name || m.source} (${m.n} trees)`, String(m.id)));
  }
  if (selected) sel.value = String(selected);
}

async function loadMission(id, { planId = null } = {}) {
  stopFollowing();
  const rec = await api(`/api/missions/${id}`);
  state.mission = rec.mission;
  state.missionId = rec.id;
  state.plan = null;
  state.job = null;
  resetJobControls();
  $("progress-text").textContent = "";
  fillFleet(rec.mission);
  $("mission-name").value = rec.mission.name || "";
  $("plan").disabled = false;
  $("fleet-upload").disabled = !$("fleet-file").files.length;
  $("bg-upload").disabled = !rec.mission.geo || !$("bg-file").files.length;
  $("mission-select").value = String(rec.id);
  clearPlan();
  state.background = null;
  drawMission(rec.mission);
  await loadHistory();
  drawBackground();
  // said once the mission is drawn and its history known
  $("mission-info").textContent =
    `Mission #${rec.id}: ${rec.mission.name || rec.source}, ${rec.n} trees, base ` +
    `(${rec.mission.base.map((v) => fmt(v)).join(", ")}), ${fleetText(rec.mission)}` +
    (rec.mission.geo ? ", geo-referenced" : ", local metres") +
    (rec.mission.skipped ? `; ${rec.mission.skipped.length} trees skipped as unsafe: ` +
      rec.mission.skipped.map((t) => t.id).join(", ") : "");
  // the plan asked for, else the newest plan that is not a what-if re-plan
  const plans = state.history.plans;
  const pick = planId ?? ([...plans].reverse().find((p) => !p.replan) || plans[plans.length - 1] || {}).id;
  if (pick !== undefined) await loadPlan(pick);
  // a job of this mission still queued or running: follow it again
  const active = state.history.jobs.filter((j) => ["queued", "running"].includes(j.status)).pop();
  if (active) follow({ ...active, mission_id: state.missionId });
}

async function loadHistory() {
  const h = await api(`/api/missions/${state.missionId}/history`);
  state.history = h;
  state.background = h.background;
  $("bg-remove").hidden = !h.background;
  $("bg-info").textContent = h.background ? `Background: ${h.background.source}.`
    : (state.mission.geo ? "An orthophoto from a mapping flight, in any CRS" +
      (state.maxUpload ? `, up to ${fmt(state.maxUpload / 1048576, 0)} MB (downsample a larger one).` : ".")
      : "Needs a geo-referenced survey (lat/lon, or x/y with a CRS).");
  drawHistory();
}

function planName(p) {
  return p.name || `Plan #${p.id}`;
}

function drawHistory() {
  const ul = $("history");
  ul.replaceChildren();
  const h = state.history;
  if (!h) return;
  const children = new Map();
  for (const p of h.plans) {
    const parent = p.parent_plan_id ?? null;
    if (!children.has(parent)) children.set(parent, []);
    children.get(parent).push(p);
  }
  const known = new Set(h.plans.map((p) => p.id));
  const add = (p, depth) => {
    const li = document.createElement("li");
    li.dataset.plan = p.id;
    if (depth) li.className = "sub";
    if (state.plan && state.plan.id === p.id) li.classList.add("current");
    const open = document.createElement("button");
    open.type = "button";
    open.className = "link open";
    open.textContent = planName(p);
    open.addEventListener("click", () => loadPlan(p.id).catch((e) => showError("history-error", e.message)));
    li.appendChild(open);
    const what = p.replan ? ` what-if: ${droneLabel(p.replan.failed_drone)} fails at ${dur(p.replan.at)}` : ` ${p.method}`;
    li.append(`${what}, ${dur(p.makespan)} `);
    const w = document.createElement("span");
    w.className = "when";
    w.textContent = when(p.created);
    li.appendChild(w);
    const acts = document.createElement("span");
    acts.className = "acts";
    for (const [label, fn] of [["rename", () => renamePlan(p)], ["delete", () => deletePlan(p)]]) {
      const b = document.createElement("button");
      b.type = "button";
      b.className = `link ${label}`;
      b.textContent = label;
      b.addEventListener("click", fn);
      acts.appendChild(b);
    }
    li.appendChild(acts);
    ul.appendChild(li);
    for (const c of children.get(p.id) || []) add(c, depth + 1);
  };
  for (const p of h.plans) {
    const parent = p.parent_plan_id ?? null;
    if (parent === null || !known.has(parent)) add(p, 0);
  }
  for (const j of h.jobs) {
    const li = document.createElement("li");
    li.dataset.job = j.id;
    li.className = j.status === "failed" ? "job-failed" : "job";
    const what = j.kind === "replan" ? `what-if re-plan of plan #${j.parent_plan_id}` : "planning";
    li.textContent = `Job #${j.id} (${what}): ${j.status}${j.error ? ": " + j.error : ""} `;
    const w = document.createElement("span");
    w.className = "when";
    w.textContent = when(j.created);
    li.appendChild(w);
    ul.appendChild(li);
  }
  if (!ul.children.length) ul.textContent = "No plans yet.";
}

async function renamePlan(p) {
  const name = window.prompt("New name for this plan", p.name || "");
  if (name === null) return;
  try {
    await jsonSend(`/api/plans/${p.id}`, { name }, "PATCH");
    await loadHistory();
    if (state.plan && state.plan.id === p.id) { state.plan.name = name.trim() || null; drawTitle(state.plan); }
  } catch (e) { showError("history-error", e.message); }
}

async function deletePlan(p) {
  if (!window.confirm(`Delete ${planName(p)}? Its what-if re-plans stay.`)) return;
  try {
    await api(`/api/plans/${p.id}`, { method: "DELETE" });
    if (state.plan && state.plan.id === p.id) { clearPlan(); drawMission(state.mission); }
    await loadHistory();
  } catch (e) { showError("history-error", e.message); }
}

async function renameMission() {
  showError("history-error", "");
  if (state.missionId === null) { showError("history-error", "Choose a mission first."); return; }
  try {
    await jsonSend(`/api/missions/${state.missionId}`, { name: $("mission-name").value }, "PATCH");
    state.mission.name = $("mission-name").value.trim();
    await refreshMissionList(state.missionId);
  } catch (e) { showError("history-error", e.message); }
}

async function deleteMission() {
  showError("history-error", "");
  if (state.missionId === null) { showError("history-error", "Choose a mission first."); return; }
  if (!window.confirm(`Delete mission #${state.missionId} with all its plans?`)) return;
  try {
    await api(`/api/missions/${state.missionId}`, { method: "DELETE" });
    state.mission = null; state.missionId = null; state.history = null;
    clearPlan();
    $("history").replaceChildren();
    for (const g of ["targets", "base-layer", "background"]) $(g).replaceChildren();
    $("map-empty").hidden = false;
    $("overlay").setAttribute("hidden", "");
    $("legend").replaceChildren();
    $("mission-info").textContent = "Mission deleted.";
    $("plan").disabled = true;
    await refreshMissionList();
  } catch (e) { showError("history-error", e.message); }
}

async function uploadMission(ev) {
  ev.preventDefault();
  clearErrors();
  const file = $("file").files[0];
  if (!file) { showError("upload-error", "Choose a tree file first."); return; }
  try {
    const form = new FormData();
    form.append("file", file);
    if ($("base").value.trim()) form.append("base", $("base").value.trim());
    for (const key of ["crs", "columns"]) if ($(key).value.trim()) form.append(key, $(key).value.trim());
    if ($("unsafe-skip").checked) form.append("unsafe_trees", "skip");
    // a mission JSON carries its own fleet (only what was edited overrides it); a CSV or
    // TSPLIB file takes the fleet from the controls
    const json = file.name.toLowerCase().endsWith(".json");
    for (const [k, v] of Object.entries(fleetFields({ onlyChanged: json }))) {
      if (v !== null) form.append(k, String(v));
    }
    const rec = await api("/api/missions/upload", { method: "POST", body: form });
    $("mapping").hidden = true;
    await refreshMissionList(rec.id);
    await loadMission(rec.id);
  } catch (e) {
    showError("upload-error", e.message);
    // a CSV whose columns were not understood: offer the mapping from its header
    if (/missing column|column mapping|columns/i.test(e.message) && /\.(csv|tsv|txt)$/i.test(file.name)) {
      const head = (await file.slice(0, 8192).text()).split(/\r?\n/).find((l) => l.trim());
      if (head && $("mapping").hidden) offerMapping(splitHeader(head));
    }
  }
}

async function loadDemo() {
  clearErrors();
  try {
    const fleet = fleetFields();
    const body = { ...fleet, drones: fleet.drones ?? 3, speed: fleet.speed ?? 1, spray_time: fleet.spray_time ?? 0 };
    for (const k of Object.keys(body)) if (body[k] === null) delete body[k];
    const rec = await jsonSend("/api/missions/demo", body);
    await refreshMissionList(rec.id);
    await loadMission(rec.id);
  } catch (e) { showError("upload-error", e.message); }
}

async function uploadFleet() {
  showError("fleet-error", "");
  const file = $("fleet-file").files[0];
  if (!file || state.missionId === null) { showError("fleet-error", "Load a mission and choose a fleet file first."); return; }
  try {
    const form = new FormData();
    form.append("file", file);
    const rec = await api(`/api/missions/${state.missionId}/fleet`, { method: "POST", body: form });
    await refreshMissionList(rec.id);
    await loadMission(rec.id);
  } catch (e) { showError("fleet-error", e.message); }
}

async function uploadBackground() {
  showError("bg-error", "");
  const file = $("bg-file").files[0];
  if (!file || state.missionId === null) { showError("bg-error", "Load a mission and choose a GeoTIFF first."); return; }
  try {
    const form = new FormData();
    form.append("file", file);
    $("bg-upload").disabled = true;
    state.background = await api(`/api/missions/${state.missionId}/background`, { method: "POST", body: form });
    await loadHistory();
    drawBackground();
  } catch (e) { showError("bg-error", e.message); }
  finally { $("bg-upload").disabled = false; }
}

async function removeBackground() {
  showError("bg-error", "");
  try {
    await api(`/api/missions/${state.missionId}/background`, { method: "DELETE" });
    state.background = null;
    await loadHistory();
    drawBackground();
  } catch (e) { showError("bg-error", e.message); }
}

// drawing --------------------------------------------------------------------------------
function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (parent) parent.appendChild(node);
  return node;
}

function niceLength(x) {
  const p = 10 ** Math.floor(Math.log10(x));
  for (const f of [5, 2, 1]) if (f * p <= x) return f * p;
  return p;
}

function drawMission(m) {
  const svg = $("map");
  const pts = [m.base, ...m.targets];
  const xs = pts.map((p) => p[0]);
  const ys = pts.map((p) => p[1]);
  const minx = Math.min(...xs), maxx = Math.max(...xs), miny = Math.min(...ys), maxy = Math.max(...ys);
  const span = Math.max(maxx - minx, maxy - miny, 1);
  const pad = 0.06 * span;
  // y points up: draw at (x, -y)
  state.view = { x: minx - pad, y: -maxy - pad, w: maxx - minx + 2 * pad, h: maxy - miny + 2 * pad };
  $("map-empty").hidden = true;
  $("overlay").removeAttribute("hidden"); // an SVG element has no .hidden
  svg.setAttribute("viewBox", `${state.view.x} ${state.view.y} ${state.view.w} ${state.view.h}`);
  state.r = span / 160;
  const tg = $("targets");
  tg.replaceChildren();
  m.targets.forEach((p, i) => {
    el("circle", { cx: p[0], cy: -p[1], r: state.r, class: "target", "data-target": i,
                   "data-id": m.ids[i] }, tg);
  });
  const bg = $("base-layer");
  bg.replaceChildren();
  const s = state.r * 6;
  el("rect", { x: m.base[0] - s / 2, y: -m.base[1] - s / 2, width: s, height: s, class: "base" }, bg);
  $("marks").replaceChildren();
  drawBackground();
  drawOverlay();
  drawLegend(null);
}

function drawBackground() {
  const g = $("background");
  g.replaceChildren();
  const b = state.background;
  if (!b) return;
  const [x0, y0, x1, y1] = b.bounds;
  el("image", { href: b.url, x: x0, y: -y1, width: x1 - x0, height: y1 - y0,
                preserveAspectRatio: "none", class: "bg" }, g);
}

// the north arrow and the scale bar, in screen pixels over the map (y up is north)
function drawOverlay() {
  const svg = $("map");
  const v = state.view;
  const w = svg.clientWidth, h = svg.clientHeight;
  if (!v || !w || !h) return;
  const mpp = Math.max(v.w / w, v.h / h); // metres per pixel (the viewBox is fitted, centred)
  $("north").setAttribute("transform", `translate(${w - 24} 24)`);
  const len = niceLength(Math.min(120, w / 3) * mpp);
  const px = len / mpp;
  const x0 = 14, y0 = h - 16;
  const line = $("scale-line");
  for (const [k, val] of Object.entries({ x1: x0, y1: y0, x2: x0 + px, y2: y0 })) line.setAttribute(k, val);
  const t = $("scale-text");
  t.setAttribute("x", x0 + px / 2);
  t.setAttribute("y", y0 - 6);
  t.textContent = len >= 1000 ? `${len / 1000} km` : `${len} m`;
  state.mpp = mpp;
}

// tree ids on hover (and on tap)
function hoverTarget(ev) {
  const c = ev.target.closest ? ev.target.closest("circle.target") : null;
  const tip = $("tooltip");
  if (!c || !state.mission) { tip.hidden = true; return; }
  const i = Number(c.dataset.target);
  const p = state.mission.targets[i];
  let text = `tree ${state.mission.ids[i]}: x ${fmt(p[0])} m, y ${fmt(p[1])} m, z ${fmt(p[2])} m`;
  if (state.plan) {
    const who = state.plan.plan.drones.find((d) => d.sorties.some((s) => s.includes(i)));
    if (who) {
      const q = who.sorties.findIndex((s) => s.includes(i));
      text += `; ${droneLabel(who.id)}, sortie ${q + 1}`;
    }
  }
  tip.textContent = text;
  tip.hidden = false;
  const wrap = $("map-wrap").getBoundingClientRect();
  const x = ev.clientX - wrap.left, y = ev.clientY - wrap.top;
  tip.style.left = `${Math.min(x + 12, wrap.width - tip.offsetWidth - 4)}px`;
  tip.style.top = `${Math.max(y - 28, 2)}px`;
}

function drawLegend(rec) {
  const lg = $("legend");
  lg.replaceChildren();
  const item = (node, text) => {
    const s = document.createElement("span");
    s.className = "item";
    s.append(node, text);
    lg.appendChild(s);
    return s;
  };
  const sym = (draw) => {
    const svg = document.createElementNS(SVG_NS, "svg");
    svg.setAttribute("width", "14"); svg.setAttribute("height", "14");
    draw(svg);
    return svg;
  };
  item(sym((s) => el("rect", { x: 2, y: 2, width: 10, height: 10, fill: "#d62728" }, s)), "base");
  item(sym((s) => el("circle", { cx: 7, cy: 7, r: 4, fill: "#222" }, s)), "tree");
  if (!rec) return;
  if (rec.replan) {
    item(sym((s) => el("circle", { cx: 7, cy: 7, r: 4, fill: "#999" }, s)), "sprayed before the failure");
    item(sym((s) => { el("path", { d: "M2 2 L12 12 M12 2 L2 12", stroke: "#c00000", "stroke-width": 2.5 }, s); }),
      "where the drone stopped");
  }
  for (const d of rec.drones) {
    if (!d.sorties) continue;
    const s = item(swatch(d.drone), `${droneLabel(d.drone)}${d.name ? " " + d.name : ""}`);
    s.dataset.drone = d.drone;
    if (d.sorties > 1) {
      const sub = document.createElement("span");
      sub.className = "sorties";
      for (let q = 0; q < d.sorties; q++) sub.append(dashSwatch(d.drone, q), `S${q + 1}`);
      s.appendChild(sub);
    }
  }
}

function swatch(k) {
  const sw = document.createElement("span");
  sw.className = "swatch";
  sw.style.background = colour(k);
  return sw;
}

function resetJobControls() {
  $("plan").disabled = state.missionId === null;
  $("cancel").hidden = true;
  $("progress").hidden = true;
}

function clearPlan() {
  state.plan = null;
  $("routes").replaceChildren();
  $("marks").replaceChildren();
  $("drone-table").tBodies[0].replaceChildren();
  $("drone-table").tFoot.replaceChildren();
  $("sortie-table").tBodies[0].replaceChildren();
  $("sorties-summary").textContent = "Sorties";
  $("drone-table").hidden = true;
  $("sorties-box").hidden = true;
  $("downloads").textContent = "Plan first.";
  $("plan-title").textContent = "No plan yet";
  $("plan-explain").hidden = true;
  $("replan-note").hidden = true;
  $("warnings").hidden = true;
  $("fail").disabled = true;
  $("fail-drone").replaceChildren();
  for (const c of $("targets").children) c.classList.remove("kept");
  drawLegend(null);
  for (const li of $("history").children) li.classList.remove("current");
}

function drawTitle(rec) {
  const gap = rec.gap === null || rec.gap === undefined ? "" : `, gap to the lower bound ${fmt(100 * rec.gap)} %`;
  const what = rec.replan ? `what-if re-plan of mission #${rec.mission_id}` : `mission #${rec.mission_id}, ${rec.method}`;
  $("plan-title").textContent = `${rec.name || "Plan #" + rec.id} (${what}): makespan ${dur(rec.makespan)}${gap}`;
  $("plan-title").dataset.plan = rec.id;
}

function stopPoint(rec) {
  const r = rec.replan;
  return r && r.stopped_at ? r.stopped_at : null;
}

function drawPlan(rec) {
  clearPlan();
  const plan = rec.plan;
  const m = plan.mission;
  drawMission(m);
  state.plan = rec;
  const rg = $("routes");
  const failed = rec.replan ? rec.replan.failed_drone : null;
  const stop = stopPoint(rec);
  const airborne = rec.replan && rec.replan.airborne;
  // one path per sortie: the drone's colour, the sortie's dash pattern; the failed
  // drone's sortie in progress ends where it stopped
  for (const s of rec.sorties) {
    const tour = plan.drones.find((d) => d.id === s.drone).sorties[s.sortie];
    let path = `M${m.base[0]} ${-m.base[1]}`;
    for (const t of tour) path += ` L${m.targets[t][0]} ${-m.targets[t][1]}`;
    const cut = s.drone === failed && stop && airborne && rec.replan.stopped_sortie === s.sortie;
    path += cut ? ` L${stop[0]} ${-stop[1]}` : ` L${m.base[0]} ${-m.base[1]}`;
    let cls = s.drone === failed ? "route failed" : "route";
    if (cut) cls += " stopped";
    const attrs = { d: path, class: cls, stroke: colour(s.drone), "data-drone": s.drone, "data-sortie": s.sortie };
    if (dash(s.sortie)) attrs["stroke-dasharray"] = dash(s.sortie);
    const p = el("path", attrs, rg);
    el("title", {}, p).textContent = `${droneLabel(s.drone)}, sortie ${s.sortie + 1}: ${tour.length} trees` +
      (s.litres === null ? "" : `, ${fmt(s.litres)} L`) + `, ${dur(s.time)}`;
  }
  if (failed !== null && stop && airborne && rec.replan.stopped_sortie === null) {
    // it was flying out on a sortie that had sprayed nothing yet
    el("path", { d: `M${m.base[0]} ${-m.base[1]} L${stop[0]} ${-stop[1]}`, class: "route failed stopped",
                 stroke: colour(failed), "data-drone": failed, "data-sortie": "stopped" }, rg);
  }
  if (rec.replan) {
    for (const t of rec.replan.kept) {
      const c = $("targets").children[t];
      if (c) c.classList.add("kept");
    }
    if (stop) {
      const k = state.r * 2.2;
      const g = el("g", { class: "fail-mark", id: "fail-mark", "data-x": stop[0], "data-y": stop[1] }, $("marks"));
      el("path", { d: `M${stop[0] - k} ${-stop[1] - k} L${stop[0] + k} ${-stop[1] + k} M${stop[0] + k} ${-stop[1] - k} L${stop[0] - k} ${-stop[1] + k}` }, g);
      el("title", {}, g).textContent = `${droneLabel(failed)} stopped here at ${dur(rec.replan.at)}`;
    }
    drawReplanNote(rec);
  }
  drawTitle(rec);
  $("plan-explain").hidden = false;
  $("drone-table").hidden = false;
  $("sorties-box").hidden = false;
  const body = $("drone-table").tBodies[0];
  for (const d of rec.drones) {
    const tr = body.insertRow();
    tr.insertCell().appendChild(swatch(d.drone));
    let label = d.drone === failed ? `${droneLabel(d.drone)} (failed)` : droneLabel(d.drone);
    if (d.name) label += ` ${d.name}`;
    for (const v of [label, d.targets, d.sorties, dur(d.working_time), dur(d.flight_time),
                     dur(d.spray_time), dur(d.swap_time), fmt(d.litres)]) tr.insertCell().textContent = v;
  }
  const met = plan.metrics;
  const tot = rec.totals;
  const foot = $("drone-table").tFoot.insertRow();
  foot.insertCell();
  for (const v of ["all", m.targets.length, tot.sorties, `longest ${dur(met.makespan)}`, "", "",
                   dur(rec.drones.reduce((a, d) => a + d.swap_time, 0)), fmt(tot.litres)]) {
    foot.insertCell().textContent = v;
  }
  drawSortieTable(rec);
  drawWarnings(rec);
  drawDownloads(rec);
  drawLegend(rec);
  const sel = $("fail-drone");
  for (const d of rec.drones) sel.add(new Option(droneLabel(d.drone), String(d.drone)));
  $("fail-time").max = met.makespan;
  if (!rec.replan) $("fail-time").value = (met.makespan / 2).toFixed(1);
  $("fail").disabled = false;
  for (const li of $("history").children) li.classList.toggle("current", Number(li.dataset.plan) === rec.id);
}

function drawReplanNote(rec) {
  const r = rec.replan;
  const note = $("replan-note");
  note.hidden = false;
  const who = droneLabel(r.failed_drone);
  let where = "";
  if (r.stopped_at) {
    const b = rec.plan.mission.base;
    const d = Math.hypot(r.stopped_at[0] - b[0], r.stopped_at[1] - b[1]);
    where = r.airborne ? `, ${fmt(d, 0)} m from the base (red cross)` : ", on the ground at the base";
  }
  const took = r.elapsed ?? r.latency;
  note.textContent = `What if ${who} fails ${dur(r.at)} after takeoff: it stops there${where}. ` +
    `Before that it sprayed ${r.kept.length} trees (grey). ` +
    (r.replanned ? `The other drones take over the ${r.replanned} trees not yet sprayed, from where they are. `
      : "Every tree was already sprayed or taken by the other drones. ") +
    (r.completion === undefined || r.completion === null ? "" :
      `The job now ends at ${dur(r.completion)} instead of ${dur(r.planned_makespan)}. `) +
    `Re-planning took ${took < 1 ? fmt(1000 * took, 0) + " ms" : fmt(took, 2) + " s"} (measured).`;
}

function drawWarnings(rec) {
  const fleet = rec.plan.mission.fleet;
  const items = [];
  for (const s of rec.sorties) {
    const d = fleet ? fleet[s.drone] : null;
    if (!d || !d.endurance) continue;
    const left = d.endurance - s.time;
    const reserve = d.reserve || 0;
    const need = Math.max(reserve, SAFETY_SHARE * d.endurance);
    if (left < need - 1e-9) {
      const why = reserve > 0 && left < reserve ? `less than its reserve of ${dur(reserve)}`
        : `less than ${fmt(100 * SAFETY_SHARE, 0)} % of the battery` + (reserve ? "" : " (no reserve is set)");
      items.push([s, `${droneLabel(s.drone)}, sortie ${s.sortie + 1} lands with ${dur(left)} of battery left ` +
        `(${fmt(100 * left / d.endurance, 0)} %): ${why}.`]);
    }
  }
  const box = $("warnings");
  box.replaceChildren();
  const m = rec.plan.mission;
  const dosed = (m.dose || []).some((q) => q > 0);
  const sprayless = m.spray_time.every((t) => t === 0);
  if (dosed && sprayless) {
    const p = document.createElement("p");
    p.className = "dose-warning";
    p.textContent = "The trees get a dose but 0 s of spraying each: set the pump flow (L/min) " +
      "so that spray times follow from the doses, or a spray time per tree.";
    box.appendChild(p);
  }
  box.hidden = !items.length && !box.children.length;
  if (!items.length) return;
  box.append("Battery warning: set a reserve (Fleet and method) to keep a margin for wind and a safe landing.");
  const ul = document.createElement("ul");
  for (const [s, text] of items) {
    const li = document.createElement("li");
    li.textContent = text;
    ul.appendChild(li);
    const tr = $("sortie-table").querySelector(`tr[data-drone="${s.drone}"][data-sortie="${s.sortie}"]`);
    if (tr) tr.classList.add("low-reserve");
  }
  box.appendChild(ul);
}

function drawDownloads(rec) {
  const dl = $("downloads");
  dl.replaceChildren();
  const why = new Map(); // reason -> the formats it rules out
  for (const x of rec.exports) {
    if (x.available === false) {
      if (!why.has(x.reason)) why.set(x.reason, []);
      why.get(x.reason).push(x);
      continue;
    }
    const a = document.createElement("a");
    a.href = x.url;
    a.textContent = x.label;
    a.dataset.format = x.key;
    a.addEventListener("click", (ev) => download(ev, x));
    dl.appendChild(a);
  }
  for (const [reason, xs] of why) {
    const p = document.createElement("p");
    p.className = "unavailable";
    p.dataset.formats = xs.map((x) => x.key).join(",");
    p.textContent = `Not available: ${xs.map((x) => x.label.replace(/ \(.*\)$/, "")).join(", ")}: ` +
      `${reason}.`;
    dl.appendChild(p);
  }
}

// a download that fails says why next to the links (a plain link would fail silently)
async function download(ev, x) {
  ev.preventDefault();
  showError("downloads-error", "");
  try {
    const res = await fetch(x.url);
    if (!res.ok) {
      let detail = `the server answered ${res.status}`;
      try { detail = (await res.json()).detail || detail; } catch (e) { /* not JSON */ }
      throw new Error(detail);
    }
    const blob = await res.blob();
    const name = /filename="([^"]+)"/.exec(res.headers.get("Content-Disposition") || "");
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name ? name[1] : `plan${x.suffix}`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  } catch (e) {
    showError("downloads-error", e instanceof TypeError ? "server unreachable, retrying; try again when it is back" : e.message);
  }
}

function dashSwatch(drone, sortie) {
  const svg = document.createElementNS(SVG_NS, "svg");
  svg.setAttribute("width", "28");
  svg.setAttribute("height", "8");
  svg.setAttribute("class", "dash-swatch");
  const attrs = { x1: 1, y1: 4, x2: 27, y2: 4, stroke: colour(drone), "stroke-width": 2 };
  if (dash(sortie)) attrs["stroke-dasharray"] = dash(sortie);
  el("line", attrs, svg);
  return svg;
}

function pct(x) {
  return x === null || x === undefined ? "–" : `${fmt(100 * x)} %`;
}

function drawSortieTable(rec) {
  const body = $("sortie-table").tBodies[0];
  for (const s of rec.sorties) {
    const tr = body.insertRow();
    tr.dataset.drone = s.drone;
    tr.dataset.sortie = s.sortie;
    tr.insertCell().appendChild(dashSwatch(s.drone, s.sortie));
    for (const v of [s.drone + 1, s.sortie + 1, s.targets, fmt(s.litres), dur(s.time), pct(s.battery),
                     pct(s.tank), dur(s.takeoff), dur(s.landing)]) tr.insertCell().textContent = v;
  }
  const t = rec.totals;
  $("sorties-summary").textContent = `Sorties: ${t.sorties} (${t.sorties} charged batteries needed), ` +
    `${t.swaps} swap(s)` + (t.litres === null ? "" : `, ${fmt(t.litres)} L in total`);
  // open when some drone flies more than once
  $("sorties-box").open = rec.drones.some((d) => d.sorties > 1);
}

async function loadPlan(id) {
  drawPlan(await api(`/api/plans/${id}`));
}

// jobs -----------------------------------------------------------------------------------
function showProgress(job) {
  const bar = $("progress");
  const text = $("progress-text");
  const p = job.progress;
  bar.hidden = !["queued", "running"].includes(job.status);
  if (p && p.fraction !== null && p.fraction !== undefined) bar.value = p.fraction; else bar.removeAttribute("value");
  let line = `Job #${job.id}: ${job.status}`;
  if (p) {
    line += `, best makespan ${dur(p.best)}`;
    if (p.gap !== null && p.gap !== undefined) line += `, gap ${fmt(100 * p.gap)} %`;
    line += `, after ${fmt(p.elapsed)} s of search`;
  }
  text.textContent = line;
}

function stopFollowing() {
  if (state.source) { state.source.close(); state.source = null; }
  if (state.poll) { clearInterval(state.poll); state.poll = null; }
}

async function jobEnded(job) {
  stopFollowing();
  const mine = state.job && state.job.id === job.id && job.mission_id === state.missionId;
  const where = state.job && state.job.kind === "replan" ? "fail-error" : "plan-error";
  state.job = null;
  if (!mine) return; // another mission is open now: its status would be stale here
  resetJobControls();
  showProgress(job);
  if (job.status === "done") {
    await loadHistory();
    await loadPlan(job.plan_id);
  } else {
    if (job.status === "failed") showError(where, `Job #${job.id} failed: ${job.error || "no reason given"}`);
    await loadHistory();
    if (state.plan) $("fail").disabled = false;
  }
}

function follow(job) {
  state.job = job;
  $("plan").disabled = true;
  $("fail").disabled = true;
  $("cancel").hidden = false;
  showProgress(job);
  const poll = () => {
    if (state.poll) return;
    state.poll = setInterval(async () => {
      try {
        const j = await api(`/api/jobs/${job.id}`);
        if (["done", "failed", "cancelled"].includes(j.status)) jobEnded(j); else showProgress(j);
      } catch (e) { showError("plan-error", e.message); }
    }, 1000);
  };
  if (!window.EventSource) { poll(); return; }
  const src = new EventSource(`/api/jobs/${job.id}/events`);
  state.source = src;
  src.addEventListener("progress", (ev) => showProgress(JSON.parse(ev.data)));
  src.addEventListener("end", (ev) => jobEnded(JSON.parse(ev.data)));
  src.onerror = () => { if (state.source === src) { src.close(); state.source = null; poll(); } };
}

async function startPlan() {
  clearErrors();
  $("progress-text").textContent = "";
  if (state.missionId === null) { showError("plan-error", "Load a mission first."); return; }
  try {
    const job = await jsonSend("/api/jobs", { mission_id: state.missionId,
                                              ...fleetFields({ onlyChanged: true }), ...solverFields() });
    follow(job);
  } catch (e) { showError("plan-error", e.message); }
}

async function failDrone() {
  clearErrors();
  $("progress-text").textContent = "";
  if (!state.plan) return;
  try {
    const t = numberInput("fail-time") ?? 0;
    const end = state.plan.plan.metrics.makespan;
    if (t > end) throw new Error(`${dur(t)} is after the plan's end (${dur(end)}), when every drone has landed.`);
    const req = { drone: Number($("fail-drone").value), time: t, ...solverFields() };
    const job = await jsonSend(`/api/plans/${state.plan.id}/fail`, req);
    follow(job);
  } catch (e) { showError("fail-error", e.message); }
}

async function cancelJob() {
  if (!state.job) return;
  try { await api(`/api/jobs/${state.job.id}/cancel`, { method: "POST" }); } catch (e) { showError("plan-error", e.message); }
}

function foldForSmallScreens() {
  if (!window.matchMedia("(max-width: 900px)").matches) {
    for (const d of document.querySelectorAll("#controls details.panel")) d.open = true;
    return;
  }
  for (const d of document.querySelectorAll("#controls details.panel")) d.open = d.id === "panel-mission";
}

async function init() {
  foldForSmallScreens();
  $("upload-form").addEventListener("submit", uploadMission);
  $("file").addEventListener("change", () => readHeader().catch(() => {}));
  $("demo").addEventListener("click", loadDemo);
  $("plan").addEventListener("click", startPlan);
  $("fail").addEventListener("click", failDrone);
  $("cancel").addEventListener("click", cancelJob);
  $("mission-rename").addEventListener("click", renameMission);
  $("mission-delete").addEventListener("click", deleteMission);
  $("fleet-upload").addEventListener("click", uploadFleet);
  $("fleet-file").addEventListener("change", () => { $("fleet-upload").disabled = state.missionId === null; });
  $("bg-upload").addEventListener("click", uploadBackground);
  $("bg-remove").addEventListener("click", removeBackground);
  $("bg-file").addEventListener("change", () => {
    $("bg-upload").disabled = !(state.mission && state.mission.geo);
  });
  $("map").addEventListener("mousemove", hoverTarget);
  $("map").addEventListener("click", hoverTarget);
  $("map").addEventListener("mouseleave", () => { $("tooltip").hidden = true; });
  window.addEventListener("resize", drawOverlay);
  for (const id of ["preset", ...Object.keys(FLEET_INPUTS)]) {
    for (const kind of ["input", "change"]) $(id).addEventListener(kind, markChanged);
  }
  $("preset").addEventListener("change", choosePreset);
  $("mission-select").addEventListener("change", (ev) => {
    clearErrors();
    if (ev.target.value) loadMission(Number(ev.target.value)).catch((e) => showError("history-error", e.message));
  });
  try {
    const [methods, limits, health, presets] = await Promise.all(
      [api("/api/methods"), api("/api/limits"), api("/api/health"), api("/api/presets")]);
    for (const p of presets.presets) {
      state.presets[p.key] = p;
      $("preset").add(new Option(p.name, p.key));
    }
    const sel = $("method");
    for (const name of methods.methods) sel.add(new Option(name, name, false, name === methods.default));
    $("time-limit").max = limits.max_time_limit;
    state.maxUpload = limits.max_upload_bytes;
    $("server-status").textContent = `v${health.version}, ${health.workers} solver process(es)`;
    await refreshMissionList();
    document.body.dataset.ready = "1";
  } catch (e) { showError("error", e.message); }
}

document.addEventListener("DOMContentLoaded", init);
