// The map page's live view: a flight that `sprayplan fly` is flying, followed over
// server-sent events (/api/live/events; the server runs with `serve --live FILE`).
// Drones move on the map, sprayed trees turn green, re-plans draw each drone's new trees.
// Uses app.js's globals ($, el, colour, drawMission, droneLabel); nothing from outside.
"use strict";

const live = { on: false, drones: {}, pos: {}, sprayed: 0, n: 0, t: 0 };

function liveLayer() {
  let g = document.getElementById("live-layer");
  if (!g) g = el("g", { id: "live-layer" }, $("map"));
  return g;
}

function liveBegin(d) {
  live.drones = {}; live.pos = {}; live.sprayed = 0; live.n = d.targets.length; live.t = 0;
  drawMission({ base: d.base, targets: d.targets, ids: d.ids });
  $("routes").replaceChildren();
  liveLayer().replaceChildren();
  $("live-log").replaceChildren();
  $("plan-title").textContent = `Live: ${d.mission || "flight"} (${d.drones} drones, ${live.n} trees)`;
  liveStatus();
}

function liveStatus(extra = "") {
  $("live-status").textContent =
    `t = ${live.t.toFixed(0)} s: ${live.sprayed}/${live.n} trees sprayed${extra ? "; " + extra : ""}`;
}

function liveDrone(k) {
  if (!live.drones[k]) {
    const g = el("g", { class: "live-drone", "data-drone": k }, liveLayer());
    el("polyline", { class: "live-next", stroke: colour(k), points: "" }, g);
    el("circle", { r: state.r * 3, fill: colour(k), class: "live-marker" }, g);
    const label = el("text", { class: "live-label", "font-size": state.r * 5 }, g);
    label.textContent = String(k + 1);
    live.drones[k] = g;
  }
  return live.drones[k];
}

function livePosition(d) {
  live.t = Math.max(live.t, d.t);
  live.pos[d.drone] = d.p;
  const g = liveDrone(d.drone);
  const c = g.querySelector("circle");
  c.setAttribute("cx", d.p[0]);
  c.setAttribute("cy", -d.p[1]);
  const label = g.querySelector("text");
  label.setAttribute("x", d.p[0] + state.r * 3.5);
  label.setAttribute("y", -d.p[1] - state.r * 3.5);
  g.dataset.phase = d.phase;
  g.dataset.battery = d.battery === null ? "" : String(d.battery);
  const line = g.querySelector("polyline");
  const pts = (line.getAttribute("points") || "").trim().split(/\s+/).filter(Boolean);
  if (pts.length) { pts[0] = `${d.p[0]},${-d.p[1]}`; line.setAttribute("points", pts.join(" ")); }
  liveStatus();
}

function liveSpray(d) {
  live.t = Math.max(live.t, d.t);
  const c = document.querySelector(`#targets circle[data-target="${d.target}"]`);
  if (c && !c.classList.contains("sprayed")) {
    c.classList.add("sprayed");
    live.sprayed += 1;
  }
  liveStatus();
}

function liveNote(text, kind) {
  const li = document.createElement("li");
  li.textContent = text;
  if (kind) li.className = kind;
  const log = $("live-log");
  log.prepend(li);
  while (log.children.length > 200) log.lastChild.remove();
}

function liveReplan(d) {
  // each drone's new trees, from where it is: the open sortie it is on, then the rest
  const targets = [...document.querySelectorAll("#targets circle")];
  for (const p of d.plans) {
    const g = liveDrone(p.drone);
    const at = live.pos[p.drone];
    const pts = at ? [`${at[0]},${-at[1]}`] : [];
    for (const x of [...p.first, ...p.sorties.flat()]) {
      const c = targets[x];
      if (c) pts.push(`${c.getAttribute("cx")},${c.getAttribute("cy")}`);
    }
    g.querySelector("polyline").setAttribute("points", pts.join(" "));
  }
  const count = d.plans.length;
  liveNote(`t = ${d.t.toFixed(1)} s: re-planned over ${count} drone(s)` +
           (d.unserved.length ? `, ${d.unserved.length} trees unserved` : ""), "replan");
}

function liveConnect() {
  const src = new EventSource("/api/live/events");
  const on = (name, fn) => src.addEventListener(name, (ev) => fn(JSON.parse(ev.data)));
  on("start", liveBegin);
  on("reset", () => liveNote("a new flight started", "replan"));
  on("position", livePosition);
  on("spray", liveSpray);
  on("replan", liveReplan);
  on("event", (d) => {
    if (d.kind !== "replan") liveNote(`t = ${Number(d.t).toFixed(1)} s: ${d.message}`, d.kind);
  });
  on("end", (d) => { live.t = Math.max(live.t, d.t || 0); liveStatus(d.summary || "the flight is over"); });
}

async function liveInit() {
  let st;
  try { st = await (await fetch("/api/live")).json(); } catch { return; }
  if (!st.feed) return;
  const panel = $("panel-live");
  panel.hidden = false;
  panel.open = true;
  live.on = true;
  if (window.EventSource) liveConnect();
  else $("live-status").textContent = "This browser has no server-sent events.";
}

document.addEventListener("DOMContentLoaded", liveInit);
