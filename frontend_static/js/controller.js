// Controller: the outer attitude controller's mode (none | PI | FPI, paper section 4), its
// per-axis gains (Eqs. 16-17: kp0, ki0, the quantisation and scaling factors), and loading a
// tuned parameter file written by `pedestal tune` (sent to PUT /api/v1/controller as is). The active values
// are what GET /api/v1/controller answers, shown after every change and every reconnection.

import { api } from "./api.js";
import { $, showFieldError, showMessage } from "./dom.js";

const AXES = ["pitch", "azimuth"];

/** A table of the per-axis gains: a row per gain, a number input per axis. */
function renderGains(box, config) {
  const names = [...new Set(AXES.flatMap((axis) => Object.keys(config[axis] ?? {})))]
    .filter((name) => AXES.some((axis) => typeof config[axis]?.[name] === "number"));
  const table = document.createElement("table");
  table.className = "gains";
  const head = table.createTHead().insertRow();
  for (const text of ["gain", ...AXES]) {
    const th = document.createElement("th");
    th.textContent = text;
    head.append(th);
  }
  const body = table.createTBody();
  for (const name of names) {
    const row = body.insertRow();
    row.insertCell().textContent = name;
    for (const axis of AXES) {
      const cell = row.insertCell();
      const value = config[axis]?.[name];
      if (typeof value !== "number") continue;
      const input = document.createElement("input");
      input.type = "number";
      input.step = "any";
      input.value = String(value);
      input.dataset.path = JSON.stringify([axis, name]);
      input.dataset.field = `${axis}.${name}`;
      input.setAttribute("aria-label", `${axis} ${name}`);
      const error = document.createElement("div");
      error.className = "field-error";
      cell.append(input, error);
    }
  }
  box.replaceChildren(table);
}

function setPath(obj, path, value) {
  let node = obj;
  for (const key of path.slice(0, -1)) node = node[key];
  node[path[path.length - 1]] = value;
}

export function initController(telemetry) {
  const form = $("ctl-form");
  const gainsBox = $("ctl-gains");
  let active = null;

  function render(config) {
    active = config;
    $("ctl-active").textContent = config.mode ?? "—";
    $("ctl-values").textContent = JSON.stringify(config, null, 2);
    for (const radio of form.querySelectorAll('input[name="mode"]')) radio.checked = radio.value === config.mode;
    if (config.inference) $("ctl-inference").value = config.inference;
    renderGains(gainsBox, config);
  }

  let loading = false;
  async function load() {
    if (loading) return;
    loading = true;
    try {
      render(await api("/controller"));
    } catch (err) {
      showMessage("ctl-msg", `GET /controller failed: ${err.message}`, "bad");
    } finally {
      loading = false;
    }
  }

  async function put(body, what) {
    try {
      render(await api("/controller", { method: "PUT", body }) ?? (await api("/controller")));
      showMessage("ctl-msg", `${what}: active mode ${active.mode}`, "ok");
    } catch (err) {
      for (const input of gainsBox.querySelectorAll("input")) {
        const message = err.fieldErrors?.[input.dataset.field];
        showFieldError(input, input.nextElementSibling, message ?? "");
      }
      showMessage("ctl-msg", `${what} refused (${err.status ?? "network"}): ${err.message}`, "bad");
    }
  }

  form.addEventListener("submit", (event) => {
    event.preventDefault();
    if (!active) return;
    const body = structuredClone(active);
    const mode = form.querySelector('input[name="mode"]:checked')?.value;
    if (mode) body.mode = mode;
    if (body.inference !== undefined) body.inference = $("ctl-inference").value;
    let ok = true;
    for (const input of gainsBox.querySelectorAll("input")) {
      const value = Number(input.value);
      const bad = input.value.trim() === "" || !Number.isFinite(value);
      showFieldError(input, input.nextElementSibling, bad ? `${input.dataset.field} needs a number` : "");
      if (bad) ok = false;
      else setPath(body, JSON.parse(input.dataset.path), value);
    }
    if (ok) put(body, "applied");
    else showMessage("ctl-msg", "fix the marked gains first", "bad");
  });

  $("ctl-preset").addEventListener("click", () => put({ preset: "table-iii" }, "preset Table III"));

  $("ctl-file").addEventListener("change", async (event) => {
    const file = event.target.files[0];
    event.target.value = "";
    if (!file) return;
    let body;
    try {
      body = JSON.parse(await file.text());
    } catch (err) {
      showMessage("ctl-msg", `${file.name} is not JSON: ${err.message}`, "bad");
      return;
    }
    put(body, `loaded ${file.name}`);
  });

  telemetry.on("connected", load);
  telemetry.on("state", (s) => {
    // A change made elsewhere (another operator, the CLI): fetch the new active values.
    if (active && s.controller?.mode && s.controller.mode !== active.mode) load();
  });
}
