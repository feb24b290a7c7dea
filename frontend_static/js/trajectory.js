// Trajectories: pick paper-sim (Eq. 22), paper-exp (Eq. 25), a sine with its parameters, or
// upload a CSV of waypoints; "Check & preview" sends it to POST /api/v1/trajectories, which
// checks it against the envelope and the motors and answers with an id, a duration and a
// preview of the path (or a 422 naming time, axis, value and limit). Only a checked trajectory
// can be started. The progress bar and time left come from the state frames.
//
// Every run first drives from wherever the dish is to the trajectory's first pose (paper-exp's
// is pitch 90°, the envelope's edge): the check result says so before Start, and the progress
// line while it happens. The preview's colours are its own (pitch green, azimuth violet), not
// the live charts' actual/desired blue and amber.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { api } from "./api.js";
import { fitLabels } from "./charts.js";
import { $, fmt, fmtDuration, refusal, showFieldError, showMessage } from "./dom.js";

export const PREVIEW_COLOURS = { pitch: "#7ee787", azimuth: "#d2a8ff" };

/** What Start will do first: the approach from `here` to the trajectory's first pose. */
export function approachText(start, here, limits) {
  if (!start) return "";
  const atEdge = [];
  for (const axis of ["pitch", "azimuth"]) {
    const v = start[`${axis}_deg`];
    if (limits && (v >= limits[`${axis}_max_deg`] || v <= limits[`${axis}_min_deg`])) {
      atEdge.push(axis);
    }
  }
  const from = here ? ` from pitch ${fmt(here.pitch_deg)}°, azimuth ${fmt(here.azimuth_deg)}°` : "";
  const edge = atEdge.length ? ` (${atEdge.join(" and ")} at the envelope's edge)` : "";
  return `Start first drives${from} to the first pose, pitch ${fmt(start.pitch_deg)}°, `
    + `azimuth ${fmt(start.azimuth_deg)}°${edge}, then runs the trajectory.`;
}

/** Parameters of a sine trajectory per axis (pedestal_core.trajectory.AxisSine):
 *  [API name, label, defaults per axis]. offset + amplitude * sin(omega t + phase). */
const SINE_PARAMS = [
  ["offset_deg", "centre °", { pitch: 45, azimuth: 0 }],
  ["amplitude_deg", "amplitude °", { pitch: 10, azimuth: 20 }],
  ["omega_rad_s", "ω rad/s", { pitch: 0.5, azimuth: 0.5 }],
  ["phase_deg", "phase °", { pitch: 0, azimuth: 0 }],
];
const SINE_DURATION_DEFAULT_S = 20;

/** A labelled input with its error line; `field` is the API's dotted field name. */
function labelledInput(field, label, input) {
  const wrap = document.createElement("label");
  wrap.className = "field";
  const text = document.createElement("span");
  text.textContent = label;
  input.id = `traj-${field.replaceAll(".", "-")}`;
  input.dataset.field = field;
  const error = document.createElement("span");
  error.className = "field-error";
  wrap.append(text, input, error);
  return wrap;
}

function numberInput(value) {
  const input = document.createElement("input");
  input.type = "number";
  input.step = "any";
  input.value = String(value);
  return input;
}

/** The sine's parameters as a table: a row per parameter, a column per axis. */
function sineTable() {
  const table = document.createElement("table");
  table.className = "gains";
  const head = table.createTHead().insertRow();
  for (const text of ["", "pitch", "azimuth"]) {
    const th = document.createElement("th");
    th.textContent = text;
    head.append(th);
  }
  const body = table.createTBody();
  const rows = [...SINE_PARAMS.map(([name, label, defaults]) => [name, label, (axis) => numberInput(defaults[axis])]),
    ["function", "function", () => {
      const select = document.createElement("select");
      for (const f of ["sin", "cos"]) select.append(new Option(f, f));
      return select;
    }]];
  for (const [name, label, make] of rows) {
    const row = body.insertRow();
    row.insertCell().textContent = label;
    for (const axis of ["pitch", "azimuth"]) {
      const input = make(axis);
      const field = `${axis}.${name}`;
      input.id = `traj-${axis}-${name}`;
      input.dataset.field = field;
      input.setAttribute("aria-label", `${axis} ${label}`);
      const error = document.createElement("div");
      error.className = "field-error";
      row.insertCell().append(input, error);
    }
  }
  return table;
}

function renderParams(kind) {
  const box = $("traj-params");
  box.replaceChildren();
  if (kind === "sine") {
    box.append(sineTable());
    box.append(labelledInput("duration_s", "duration s", numberInput(SINE_DURATION_DEFAULT_S)));
  } else if (kind === "csv") {
    const input = document.createElement("input");
    input.type = "file";
    input.accept = ".csv,text/csv";
    box.append(labelledInput("file", "waypoints CSV", input));
    const hint = document.createElement("div");
    hint.className = "limits";
    hint.textContent = "rows of t_s, pitch_deg, azimuth_deg (a header line is allowed)";
    box.append(hint);
  }
}

/** The request for the chosen kind: {body} (JSON) or {form} (CSV upload, field "file"). */
function buildRequest(kind) {
  if (kind === "csv") {
    const input = $("traj-file");
    const file = input.files[0];
    if (!file) return { missing: [input, "choose a CSV file first"] };
    const form = new FormData();
    form.append("file", file, file.name);
    return { form };
  }
  if (kind === "sine") {
    const body = { kind: "sine", duration_s: Number($("traj-duration_s").value) };
    for (const axis of ["pitch", "azimuth"]) {
      body[axis] = { function: $(`traj-${axis}-function`).value };
      for (const [name] of SINE_PARAMS) body[axis][name] = Number($(`traj-${axis}-${name}`).value);
    }
    return { body };
  }
  return { body: { kind } };
}

/** The form input a 422's field belongs to: the field itself (a sine parameter), the axis's
 *  amplitude for an envelope violation of that axis ("pitch_deg"), the file for a CSV line. */
function inputFor(field) {
  const byField = (name) => document.querySelector(`#traj-params [data-field="${CSS.escape(name)}"]`);
  const axis = /^(pitch|azimuth)(_deg)?$/.exec(field)?.[1];
  if (byField(field)) return byField(field);
  if (axis) return byField(`${axis}.amplitude_deg`);
  if (/^(csv line|file|text)/.test(field)) return byField("file");
  return null;
}

/** Put each 422 message beside the parameter field it concerns, if it is on the form. */
function showParamErrors(err) {
  const messages = [];
  for (const [field, message] of Object.entries(err.fieldErrors ?? {})) {
    const input = inputFor(field);
    if (input) showFieldError(input, input.nextElementSibling, message);
    messages.push(message);
  }
  return messages;
}

function clearParamErrors() {
  for (const el of document.querySelectorAll("#traj-params .field-error")) el.textContent = "";
  for (const el of document.querySelectorAll("#traj-params [aria-invalid]")) el.removeAttribute("aria-invalid");
}

export function initTrajectory(telemetry, config) {
  const kindSelect = $("traj-kind");
  const startButton = $("traj-start");
  const previewBox = $("traj-preview");
  let checked = null;
  let preview = null;

  let here = null;
  const invalidate = () => {
    checked = null;
    startButton.disabled = true;
  };
  const enableStart = () => {
    startButton.disabled = !checked || !telemetry.connected;
    startButton.title = telemetry.connected ? "" : "not connected to the console service";
  };
  kindSelect.addEventListener("change", () => {
    renderParams(kindSelect.value);
    invalidate();
    showMessage("traj-check-result", "");
  });
  $("traj-params").addEventListener("input", invalidate);
  $("traj-params").addEventListener("change", invalidate);
  renderParams(kindSelect.value);

  $("traj-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    invalidate();
    clearParamErrors();
    const request = buildRequest(kindSelect.value);
    if (request.missing) {
      const [input, text] = request.missing;
      showFieldError(input, input.nextElementSibling, text);
      return;
    }
    showMessage("traj-check-result", "checking…");
    try {
      const info = await api("/trajectories", { method: "POST", body: request.body, form: request.form });
      checked = info;
      enableStart();
      showMessage("traj-check-result",
        `check passed: ${info.name ?? kindSelect.value}, duration ${fmtDuration(info.duration_s)} (id ${info.id})\n`
        + approachText(info.start, here, config?.limits), "ok");
      preview = drawPreview(previewBox, preview, info.preview);
    } catch (err) {
      preview?.destroy();
      preview = null;
      previewBox.textContent = "no preview: the check failed";
      const rest = showParamErrors(err);
      showMessage("traj-check-result", rest.length
        ? `check failed (${err.status}): ${rest.join("; ")}` : refusal(err, "check failed"), "bad");
    }
  });

  startButton.addEventListener("click", async () => {
    if (!checked) return;
    try {
      await api(`/trajectories/${encodeURIComponent(checked.id)}/start`, { method: "POST" });
      showMessage("traj-check-result", `started ${checked.name ?? checked.id}`, "ok");
    } catch (err) {
      showMessage("traj-check-result", refusal(err, "start refused"), "bad");
    }
  });

  $("traj-stop").addEventListener("click", async () => {
    try {
      await api("/stop", { method: "POST" });
    } catch (err) {
      showMessage("traj-check-result", refusal(err, "stop failed"), "bad");
    }
  });

  // A restarted server has forgotten its trajectories: after a reconnection, ask whether the
  // checked one is still there, and if not, have it checked again before it can start.
  telemetry.on("connected", async () => {
    const id = checked?.id;
    if (!id) return;
    try {
      await api(`/trajectories/${encodeURIComponent(id)}`);
    } catch (err) {
      if (checked?.id === id && err.status === 404) {
        invalidate();
        showMessage("traj-check-result", "the server restarted: check the trajectory again");
      }
    }
  });

  let last = null;
  let fresh = true; // the first frame after (re)connecting always renders
  telemetry.on("state", (s) => {
    here = s;
    const current = s.trajectory ?? null;
    if (current || last || fresh) renderProgress(current, last, s.mode);
    last = current;
    fresh = false;
  });
  telemetry.on("link", ({ connected }) => {
    enableStart();
    if (!connected) {
      last = null;
      fresh = true;
      $("traj-progress").value = 0;
      $("traj-progress-text").textContent = "unknown while disconnected";
    }
  });
}

/** The progress bar and its text from the state's `trajectory`; `last` is the previous one, so
 *  that a run that ended early (stop, estop, a goto) says where it ended. */
function renderProgress(trajectory, last, mode) {
  const bar = $("traj-progress");
  const text = $("traj-progress-text");
  if (!trajectory) {
    if (!last) {
      bar.value = 0;
      text.textContent = "no trajectory running";
    } else if (last.phase === "done") {
      text.textContent = `${last.name} finished after ${fmtDuration(last.duration_s)}`;
    } else {
      text.textContent = `${last.name} ended at ${fmt(100 * (last.progress ?? 0), 0)} % (mode ${mode})`;
    }
    return;
  }
  bar.value = trajectory.progress ?? 0;
  if (trajectory.phase === "done") {
    text.textContent = `${trajectory.name}: finished after ${fmtDuration(trajectory.duration_s)}, holding its last pose`;
    return;
  }
  if (trajectory.phase === "approach") {
    bar.value = 0;
    text.textContent = `${trajectory.name}: approaching its first pose before the run`;
    return;
  }
  const left = trajectory.duration_s - trajectory.elapsed_s;
  const phase = trajectory.phase && trajectory.phase !== "running" ? ` (${trajectory.phase})` : "";
  text.textContent = `${trajectory.name}${phase}: ${fmt(100 * (trajectory.progress ?? 0), 0)} %, `
    + `${fmtDuration(left)} left of ${fmtDuration(trajectory.duration_s)}`;
}

/** Plot the preview the server returned: pitch and azimuth against time. */
function drawPreview(box, chart, previewData) {
  if (!previewData) {
    chart?.destroy();
    box.textContent = "the server sent no preview";
    return null;
  }
  const data = [previewData.t_s, previewData.pitch_deg, previewData.azimuth_deg];
  if (chart) {
    chart.setData(data);
    return chart;
  }
  box.replaceChildren();
  const axis = { stroke: "#8a96a6", grid: { stroke: "#2c3542", width: 1 }, ticks: { stroke: "#2c3542" } };
  return new uPlot({
    title: "Preview (°)",
    width: Math.max(200, box.clientWidth),
    height: 180,
    scales: { x: { time: false } },
    legend: { live: false },
    axes: [{ ...axis, label: "t (s)", labelSize: 18, space: 40 }, { ...axis, size: fitLabels, space: 24 }],
    series: [
      { label: "t" },
      { label: "pitch", stroke: PREVIEW_COLOURS.pitch, width: 1.5 },
      { label: "azimuth", stroke: PREVIEW_COLOURS.azimuth, width: 1.5 },
    ],
  }, data, box);
}
