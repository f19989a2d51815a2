// hytrack ground, web view: the WebSocket to `hytrack ground --web`, the values and the buttons.
// The server sends a snapshot on connect and what is new ten times a second (ground/web.py
// describes the messages); every number shown comes from ground/telemetry.py's model.

import { TimePlots, TopView } from "./plots.js";
import { View3D } from "./view3d.js";

const store = {
  flight: null,
  next: 0, // number of the next sample expected
  t: [],
  pos: [],
  w: [],
  posMax: [],
  wMax: [],
  h: [],
  V2: [],
  thrust: [],
  p: [],
  pd: [],
  armed: [],
  jumps: [],
  status: null,
  info: null,
  messages: 0,
};

function reset(flight) {
  store.flight = flight;
  store.next = 0;
  for (const k of ["t", "pos", "w", "posMax", "wMax", "h", "V2", "thrust", "p", "pd", "armed", "jumps"])
    store[k] = [];
}

function ingest(msg) {
  if (msg.flight !== store.flight) reset(msg.flight);
  const hist = msg.history;
  const skip = Math.max(0, store.next - msg.first);
  const n = hist.t_s.length;
  for (let i = skip; i < n; i++) {
    store.t.push(hist.t_s[i]);
    store.pos.push(hist.pos_err_m[i]);
    store.w.push(hist.w_err_rad_s[i]);
    store.posMax.push(hist.pos_err_max_m[i]);
    store.wMax.push(hist.w_err_max_rad_s[i]);
    store.h.push(hist.h[i]);
    store.V2.push(hist.V2[i]);
    store.thrust.push(hist.thrust[i]);
    store.p.push(hist.p_enu_m[i]);
    store.pd.push(hist.pd_enu_m[i]);
    store.armed.push(hist.armed[i]);
  }
  store.next = Math.max(store.next, msg.first + n);
  store.jumps = msg.jumps_t_s;
  store.status = msg.status;
}

// --- values -------------------------------------------------------------------------------

const $ = (id) => document.getElementById(id);

function show(id, raw, text, cls) {
  const el = $(id);
  el.textContent = raw === null || raw === undefined ? "—" : text;
  el.dataset.value = raw === null || raw === undefined ? "" : JSON.stringify(raw);
  if (cls !== undefined) {
    el.classList.remove("good", "fair", "bad", "dim");
    if (cls) el.classList.add(cls);
  }
}

const fixed = (d) => (v) => v.toFixed(d);
const signed = (d) => (v) => (v >= 0 ? "+" : "") + v.toFixed(d);
const vec = (f) => (v) => v.map(f).join("  ");
function g4(v) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e-4 && a < 1e4) return String(Number(v.toPrecision(4)));
  return v.toExponential(3).replace(/\.?0+e/, "e");
}
function grade(v, good, fair) {
  if (v === null || v === undefined) return "dim";
  return v < good ? "good" : v < fair ? "fair" : "bad";
}
const fmt = (v, f, unit = "") => (v === null || v === undefined ? "—" : f(v) + (unit ? ` ${unit}` : ""));

function showStatus(s) {
  const link = s.link;
  const badge = $("link-badge");
  badge.className = `badge ${link === "UP" ? "up" : link === "LOST" ? "lost" : "waiting"}`;
  badge.dataset.value = link;
  const ended = link === "ENDED";
  badge.className = `badge ${link === "UP" ? "up" : link === "LOST" ? "lost" : ended ? "ended" : "waiting"}`;
  badge.textContent =
    link === "UP"
      ? "LINK UP"
      : link === "LOST"
        ? `LINK LOST: no heartbeat for ${s.heartbeat_age_s.toFixed(1)} s`
        : ended
          ? `FLIGHT ENDED${s.t_s === null ? "" : ` at t = ${s.t_s.toFixed(2)} s`}`
          : "WAITING for the controller's heartbeat";
  document.body.classList.toggle("stale", link !== "UP");
  document.body.classList.toggle("tracker-stale", s.tracker_stale);

  const armed = $("armed-badge");
  armed.className = `badge ${s.armed === null || ended ? "none" : s.armed ? "armed" : "disarmed"}`;
  armed.textContent = s.armed === null ? "—" : ended ? "— (flight ended)" : s.armed ? "ARMED" : "disarmed";
  armed.dataset.value = s.armed === null ? "" : ended ? "ended" : String(s.armed);

  $("head-t").textContent = fmt(s.t_s, fixed(2));
  show("v-t_s", s.t_s, fmt(s.t_s, fixed(3), "s"));
  show(
    "v-tracker_t_s",
    s.tracker_t_s,
    fmt(s.tracker_t_s, (v) => `t = ${v.toFixed(3)} s${s.tracker_stale ? " — STALE: tracker idle" : ""}`),
    s.tracker_stale ? "bad" : "",
  );
  show("v-w_err_peak_rad_s", s.w_err_peak_rad_s, fmt(s.w_err_peak_rad_s, fixed(4), "rad/s"));
  show("v-p_now_enu_m", s.p_now_enu_m, fmt(s.p_now_enu_m, vec(signed(4)), "m"));
  show("v-pos_err_m", s.pos_err_m, fmt(s.pos_err_m, fixed(4), "m"), grade(s.pos_err_m, 0.1, 0.5));
  show(
    "v-w_err_rad_s",
    s.w_err_rad_s,
    fmt(s.w_err_rad_s, fixed(4), "rad/s"),
    grade(s.w_err_rad_s, 0.1, 1.0),
  );
  const ms = (v) => (1e3 * v).toFixed(1);
  show(
    "v-latency_s",
    s.latency_s,
    s.latency_s === 0 ? "0 ms (lockstep, compensation off or under a physics step)" : fmt(s.latency_s, (v) => (1e3 * v).toFixed(2), "ms"),
  );
  show(
    "v-horizon_s",
    s.horizon_s,
    s.horizon_s === 0 ? "0 (plain law)" : fmt(s.horizon_s, ms, "ms"),
  );
  const sat = s.saturation || {};
  const hasSat = Object.keys(sat).length > 0;
  $("row-saturation").hidden = !hasSat;
  $("row-mixer").hidden = !hasSat;
  if (hasSat) {
    const pct = (name) => (sat[name] === undefined ? "—" : (100 * sat[name]).toFixed(1));
    const worst = Math.max(...Object.values(sat));
    const cls = worst === 0 ? "good" : worst < 0.05 ? "fair" : "bad";
    const rotors = [1, 2, 3, 4].map((i) => sat[`sat_r${i}`]);
    show("v-sat_rotors", rotors, `${[1, 2, 3, 4].map((i) => pct(`sat_r${i}`)).join("  ")} %`, cls);
    show(
      "v-sat_mixer",
      [sat.sat_yaw, sat.sat_thr, sat.sat_rp],
      `yaw ${pct("sat_yaw")}  thrust ${pct("sat_thr")}  roll/pitch ${pct("sat_rp")} %`,
      cls,
    );
  }
  show("v-h", s.h, fmt(s.h, (v) => (v > 0 ? "+1" : v < 0 ? "−1" : String(v))));
  show("v-V2", s.V2, fmt(s.V2, g4));
  show("v-jumps", s.jumps, fmt(s.jumps, String));
  show("v-last_jump_t_s", s.last_jump_t_s, fmt(s.last_jump_t_s, (v) => `t = ${v.toFixed(3)}`, "s"));
  show("v-thrust", s.thrust, fmt(s.thrust, fixed(3), "of full scale"));
  const b = s.belief;
  show("v-mass", b && b.mass_kg, b ? `${b.mass_kg.toFixed(3)} kg (model ${b.model_mass_kg.toFixed(3)} kg)` : "—");
  show("v-inertia", b && b.inertia_factor, b ? `×${b.inertia_factor.map((f) => f.toFixed(2)).join(" ")} of the model` : "—");
  show("v-push", b && b.push_ned_n, b ? fmt(b.push_ned_n, vec(signed(3)), "N NED") : "—");
  show("v-torque", b && b.torque_frd_nm, b ? fmt(b.torque_frd_nm, vec(signed(4)), "N m FRD") : "—");
  show("v-p_enu_m", s.p_enu_m, fmt(s.p_enu_m, vec(signed(4)), "m"));
  show("v-pd_enu_m", s.pd_enu_m, fmt(s.pd_enu_m, vec(signed(4)), "m"));
  show("v-q_enu_flu", s.q_enu_flu, fmt(s.q_enu_flu, vec(signed(4))));
  show("v-euler_deg", s.euler_deg, fmt(s.euler_deg, vec(signed(1)), "deg"));

  const age = s.heartbeat_age_s;
  show("v-heartbeat", age, fmt(age, (v) => `${v.toFixed(1)} s ago`), link === "UP" ? "" : "bad");
  show("v-system_status", s.system_status, s.system_status, s.system_status === "CRITICAL" ? "bad" : "");
  const sensors = s.sensors_healthy;
  show("v-sensors", sensors, sensors ? "healthy" : "UNHEALTHY (no vehicle state)", sensors ? "" : "bad");
  $("v-listen").textContent = s.listen;
  $("v-controller").textContent = s.controller;
  show(
    "v-received",
    s.received,
    `${s.received}, lost ${s.lost} (${(100 * s.loss_fraction).toFixed(2)} %), bad ${s.bad_frames}`,
  );
  show("v-link_losses", s.link_losses, String(s.link_losses));
  show("v-signing", s.signing, s.signing, s.signing_problem ? "bad" : "");
  const names = $("param-names");
  const known = Object.keys(s.params || {});
  if (names.childElementCount !== known.length) {
    names.replaceChildren(
      ...known.map((name) => {
        const option = document.createElement("option");
        option.value = name;
        option.label = `${name} = ${g4(s.params[name])}`;
        return option;
      }),
    );
  }

  const rates = $("rates");
  rates.replaceChildren(
    ...Object.entries(s.rates_hz).map(([kind, hz]) => {
      const tr = document.createElement("tr");
      for (const text of [kind, hz.toFixed(1)]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      return tr;
    }),
  );

  const texts = $("texts");
  if (s.texts.length) {
    texts.replaceChildren(
      ...s.texts
        .slice()
        .reverse()
        .map((t) => {
          const li = document.createElement("li");
          for (const [cls, text] of [
            ["dim", t.time],
            [`sev-${t.severity}`, t.severity],
            ["", t.text],
          ]) {
            const span = document.createElement("span");
            if (cls) span.className = cls;
            span.textContent = text;
            li.appendChild(span);
          }
          return li;
        }),
    );
  }

  const cmd = s.command;
  const cmdEl = $("v-command");
  cmdEl.textContent = cmd ? cmd.text : "—";
  cmdEl.dataset.value = cmd ? cmd.text : "";
  cmdEl.className = cmd ? (cmd.accepted ? "good" : cmd.answered ? "bad" : "fair") : "";
}

// --- plots ----------------------------------------------------------------------------------

// Intervals [t0, t1] of simulated time with the controller disarmed (shaded in the plots).
function disarmedSpans() {
  const spans = [];
  let start = null;
  for (let i = 0; i < store.t.length; i++) {
    const off = store.armed[i] === false;
    if (off && start === null) start = i > 0 ? store.t[i - 1] : store.t[i];
    if (!off && start !== null) {
      spans.push([start, store.t[i]]);
      start = null;
    }
  }
  if (start !== null && store.t.length) spans.push([start, store.t[store.t.length - 1]]);
  return spans;
}

const plots = new TimePlots(() => store.jumps, disarmedSpans);
const topView = new TopView($("topview"));
const view3d = new View3D($("view3d"));
let drawPending = false;

function last(a) {
  for (let i = a.length - 1; i >= 0; i--) if (a[i]) return a[i];
  return null;
}

function draw() {
  drawPending = false;
  plots.setData(store);
  topView.setData(store.p, store.pd);
  view3d.setData(store.p, store.pd, last(store.p), last(store.pd), store.status?.q_enu_flu);
  if (store.status) showStatus(store.status);
}

function scheduleDraw() {
  if (!drawPending) {
    drawPending = true;
    requestAnimationFrame(draw);
  }
}

// --- the socket -----------------------------------------------------------------------------

let socket = null;

function pageLink(state) {
  const el = $("page-link");
  el.dataset.value = state;
  el.className = `badge ${state === "live" ? "up" : state === "connecting" ? "waiting" : "lost"}`;
  el.textContent = state === "live" ? "page live" : state === "connecting" ? "connecting" : "server gone, retrying";
  for (const id of ["btn-arm", "btn-disarm", "btn-param"]) $(id).disabled = state !== "live";
}

function connect() {
  pageLink("connecting");
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  // the access token of a view served beyond loopback rides along (it is also a cookie)
  socket = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  socket.onopen = () => pageLink("live");
  socket.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    store.messages++;
    if (msg.type === "snapshot") {
      store.info = msg.info;
      reset(msg.flight);
      ingest(msg);
    } else if (msg.type === "update") {
      ingest(msg);
    } else if (msg.type === "error") {
      console.warn(`hytrack ground: ${msg.message}`);
      return;
    }
    scheduleDraw();
  };
  socket.onclose = () => {
    pageLink("gone");
    setTimeout(connect, 1000);
  };
}

function sendArm(arm) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ type: "arm", arm }));
}
$("btn-arm").addEventListener("click", () => sendArm(true));
$("param-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const name = $("param-name").value.trim().toUpperCase();
  const value = Number($("param-value").value);
  if (name && $("param-value").value !== "" && Number.isFinite(value) && socket?.readyState === WebSocket.OPEN)
    socket.send(JSON.stringify({ type: "param", name, value }));
});
$("btn-disarm").addEventListener("click", () => sendArm(false));

// For tests and the curious: the page's data, the plots' point counts.
window.hytrack = {
  store,
  points: () => ({ ...plots.points(), top: store.p.length, view3d: view3d.ok ? view3d.points : null }),
  webgl: () => view3d.ok,
};

connect();
