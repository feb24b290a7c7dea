// Satellite passes: predict from a TLE (POST /api/v1/track with start=false), list the passes,
// track one (start=true), cancel (DELETE /api/v1/track), and a polar plot of the selected pass
// with the satellite's position now (target), the loop's reference (command) and the dish
// (actual), plus a countdown to AOS / LOS on the server's clock (the reply's now_unix_s), and
// the element set's epoch and age at the pass: stale sets are flagged, and one past its limit
// is refused by the server unless "accept stale" is ticked. The panel builds its own card in
// <main>.

import { api } from "./api.js";
import { fmt, fmtDuration, showMessage } from "./dom.js";

const HTML = `
  <h2>Satellite passes</h2>
  <form id="passes-form" class="passes-form" autocomplete="off">
    <label>TLE (2 or 3 lines)<textarea id="passes-tle" rows="3" cols="72" spellcheck="false"></textarea></label>
    <label>latitude ° <input id="passes-lat" type="text" size="9"></label>
    <label>longitude ° <input id="passes-lon" type="text" size="9"></label>
    <label>height m <input id="passes-h" type="text" size="6" value="0"></label>
    <label><input id="passes-accept-stale" type="checkbox"> accept a stale element set</label>
    <button id="passes-predict" class="btn small" type="submit">Predict</button>
    <button id="passes-track" class="btn small" type="button" disabled>Track selected</button>
    <button id="passes-cancel" class="btn small" type="button">Cancel track</button>
  </form>
  <div class="msg" id="passes-msg" aria-live="polite"></div>
  <div class="msg" id="passes-epoch" aria-live="polite"></div>
  <div class="passes-body">
    <table class="passes">
      <thead><tr><th>#</th><th>AOS (UTC)</th><th>LOS (UTC)</th><th>duration</th><th>max el °</th></tr></thead>
      <tbody id="passes-rows"><tr><td colspan="5">—</td></tr></tbody>
    </table>
    <div>
      <canvas id="passes-polar" width="320" height="320" aria-label="polar plot of the pass"></canvas>
      <div id="passes-countdown" class="countdown">—</div>
      <div id="passes-legend" class="legend"><b style="color:#8a96a6">path</b> ·
        <b style="color:#ff7b72">target</b> · <b style="color:#7ee787">command</b> ·
        <b style="color:#4aa3ff">actual</b></div>
    </div>
  </div>`;

const state = { passes: [], selected: -1, job: null, snapshot: null, body: null, clockOffsetS: 0 };

/** The server's time now (its clock, not the browser's: passes are predicted on it). */
function serverNowS() {
  return Date.now() / 1000 + state.clockOffsetS;
}

function showElementSet(es) {
  if (!es) { showMessage("passes-epoch", ""); return; }
  const age = `${fmt(Math.abs(es.age_days), 1)} days ${es.age_days >= 0 ? "old" : "before its epoch"}`;
  const limits = `warn > ${fmt(es.warn_age_days, 1)} d, refused > ${fmt(es.max_age_days, 1)} d`;
  const text = `element set epoch ${es.epoch_utc}, ${age} at the pass (${es.status}; ${limits})`;
  showMessage("passes-epoch", es.status === "fresh" ? text : `${text}: ${es.message}`,
    es.status === "fresh" ? "ok" : "bad");
}

function utc(unixS) {
  return new Date(unixS * 1000).toISOString().slice(11, 19);
}

/** Canvas point of (azimuth, elevation): north up, east right, zenith at the centre. */
export function polarXY(azimuthDeg, elevationDeg, size) {
  const r = (size / 2 - 12) * (90 - Math.max(0, Math.min(90, elevationDeg))) / 90;
  const a = (azimuthDeg * Math.PI) / 180;
  return [size / 2 + r * Math.sin(a), size / 2 - r * Math.cos(a)];
}

/** The satellite's direction at time t from a path {t_unix_s, azimuth_deg, elevation_deg}. */
export function pathAt(path, t) {
  const ts = path.t_unix_s;
  if (!ts.length || t < ts[0] || t > ts[ts.length - 1]) return null;
  let i = 1;
  while (i < ts.length - 1 && ts[i] < t) i += 1;
  const f = (t - ts[i - 1]) / ((ts[i] - ts[i - 1]) || 1);
  let d = path.azimuth_deg[i] - path.azimuth_deg[i - 1];
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return {
    azimuth: path.azimuth_deg[i - 1] + f * d,
    elevation: path.elevation_deg[i - 1] + f * (path.elevation_deg[i] - path.elevation_deg[i - 1]),
  };
}

function dot(ctx, size, az, el, color) {
  const [x, y] = polarXY(az, el, size);
  ctx.fillStyle = color;
  ctx.beginPath();
  ctx.arc(x, y, 5, 0, 2 * Math.PI);
  ctx.fill();
}

/** The empty sky plot: elevation rings at 0, 30 and 60 degrees and the four compass points
 *  (in `labelColour` on the console's dark ground). Shared with the readouts' sky plot. */
export function drawSkyGrid(ctx, size, { labelColour = "#dde3ea", font = "bold 11px system-ui, sans-serif" } = {}) {
  ctx.clearRect(0, 0, size, size);
  ctx.strokeStyle = "#3a4553";
  ctx.lineWidth = 1;
  for (const el of [0, 30, 60]) {
    ctx.beginPath();
    ctx.arc(size / 2, size / 2, (size / 2 - 12) * (90 - el) / 90, 0, 2 * Math.PI);
    ctx.stroke();
  }
  ctx.fillStyle = labelColour;
  ctx.font = font;
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  const edge = 6;
  for (const [label, x, y] of [["N", size / 2, edge], ["S", size / 2, size - edge],
    ["E", size - edge, size / 2], ["W", edge, size / 2]]) {
    ctx.fillText(label, x, y);
  }
}

function draw() {
  const canvas = document.getElementById("passes-polar");
  const ctx = canvas.getContext("2d");
  const size = canvas.width;
  drawSkyGrid(ctx, size);
  const p = state.passes[state.selected];
  if (p?.path) {
    ctx.strokeStyle = "#8a96a6";
    ctx.lineWidth = 2;
    ctx.beginPath();
    p.path.azimuth_deg.forEach((az, i) => {
      const [x, y] = polarXY(az, p.path.elevation_deg[i], size);
      if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
    });
    ctx.stroke();
    const now = pathAt(p.path, serverNowS());
    if (now) dot(ctx, size, now.azimuth, now.elevation, "#ff7b72");
  }
  const s = state.snapshot;
  if (s?.target) dot(ctx, size, s.target.azimuth_deg, s.target.pitch_deg, "#7ee787");
  if (s) dot(ctx, size, s.azimuth_deg, s.pitch_deg, "#4aa3ff");
}

function countdown() {
  const el = document.getElementById("passes-countdown");
  const p = state.job?.plan?.pass ?? state.passes[state.selected];
  if (!p) { el.textContent = "—"; return; }
  const now = serverNowS();
  const phase = state.job ? ` · track ${state.job.phase}` : "";
  if (now < p.aos_unix_s) el.textContent = `AOS in ${fmtDuration(p.aos_unix_s - now)}${phase}`;
  else if (now < p.los_unix_s) el.textContent = `LOS in ${fmtDuration(p.los_unix_s - now)}${phase}`;
  else el.textContent = `pass over${phase}`;
}

function renderRows() {
  const body = document.getElementById("passes-rows");
  body.replaceChildren();
  if (!state.passes.length) {
    body.innerHTML = `<tr><td colspan="5">no pass in this window</td></tr>`;
    return;
  }
  state.passes.forEach((p, i) => {
    const row = document.createElement("tr");
    row.dataset.index = String(i);
    if (i === state.selected) row.classList.add("selected");
    for (const text of [String(i), utc(p.aos_unix_s), utc(p.los_unix_s),
      fmtDuration(p.duration_s), fmt(p.max_elevation_deg, 1)]) {
      const td = document.createElement("td");
      td.textContent = text;
      row.append(td);
    }
    row.addEventListener("click", () => select(i));
    body.append(row);
  });
}

function select(i) {
  state.selected = i;
  document.getElementById("passes-track").disabled = i < 0;
  renderRows();
  draw();
  countdown();
}

function request(start) {
  const body = {
    tle: document.getElementById("passes-tle").value,
    pass_index: Math.max(state.selected, 0),
    start,
    accept_stale: document.getElementById("passes-accept-stale").checked,
  };
  const lat = document.getElementById("passes-lat").value.trim();
  const lon = document.getElementById("passes-lon").value.trim();
  if (lat !== "" || lon !== "") {
    body.observer = {
      latitude_deg: Number(lat), longitude_deg: Number(lon),
      height_m: Number(document.getElementById("passes-h").value || 0),
    };
  }
  return body;
}

async function send(start) {
  showMessage("passes-msg", start ? "planning…" : "predicting…");
  try {
    const reply = await api("/track", { method: "POST", body: request(start) });
    state.passes = reply.passes;
    state.clockOffsetS = reply.now_unix_s - Date.now() / 1000;
    showElementSet(reply.element_set);
    if (state.selected >= state.passes.length || state.selected < 0) state.selected = 0;
    if (reply.job) state.job = reply.job;
    const deps = reply.job?.plan?.deviations ?? [];
    const note = deps.map((d) => `${d.cause} ${fmt(d.duration_s, 1)} s (≤ ${fmt(d.max_error_deg, 2)}°)`);
    showMessage("passes-msg", reply.job
      ? `tracking ${reply.satellite}${note.length ? `; cannot follow exactly: ${note.join(", ")}` : ""}`
      : `${reply.passes.length} pass(es) of ${reply.satellite}`, "ok");
    select(state.selected);
  } catch (err) {
    showMessage("passes-msg", err.message, "bad");
  }
}

export function initPasses(telemetry) {
  const main = document.querySelector("main") ?? document.body;
  const card = document.createElement("section");
  card.className = "card wide";
  card.id = "passes";
  card.setAttribute("aria-label", "satellite passes");
  card.innerHTML = HTML;
  main.append(card);
  document.getElementById("passes-form").addEventListener("submit", (event) => {
    event.preventDefault();
    send(false);
  });
  document.getElementById("passes-track").addEventListener("click", () => send(true));
  document.getElementById("passes-cancel").addEventListener("click", async () => {
    try {
      state.job = await api("/track", { method: "DELETE" });
      showMessage("passes-msg", "track cancelled", "ok");
    } catch (err) {
      showMessage("passes-msg", err.message, "bad");
    }
  });
  telemetry.on("state", (snapshot) => { state.snapshot = snapshot; });
  setInterval(() => { draw(); countdown(); }, 500);
  setInterval(async () => {
    if (!state.job || ["done", "cancelled", "failed"].includes(state.job.phase)) return;
    try { state.job = await api("/track"); } catch { /* the link panel reports outages */ }
  }, 2000);
  draw();
}
