// Go-to: pitch, azimuth and an optional rate limit, checked against the server's envelope
// (GET /api/v1/config) as the operator types. The server stays the judge: if POST /goto is
// refused, its 422 message appears beside the field it names, a 409 under the form. Go is
// disabled while the console is not connected; the form says when the move has arrived.

import { api } from "./api.js";
import { $, fmt, refusal, showFieldError, showMessage } from "./dom.js";

/** Within this of the goal on both axes a go-to that has ended counts as arrived. */
const ARRIVED_DEG = 0.05;

/** The fields of the form, keyed by the API's field names. */
const FIELDS = {
  pitch_deg: { input: "goto-pitch", error: "goto-pitch-error", label: "pitch", required: true },
  azimuth_deg: { input: "goto-azimuth", error: "goto-azimuth-error", label: "azimuth", required: true },
  max_rate_deg_s: { input: "goto-rate", error: "goto-rate-error", label: "max rate", required: false },
};

/** The error for one field's text, or "" when it is acceptable. */
export function checkField(name, text, config, badInput = false) {
  const spec = FIELDS[name];
  const trimmed = text.trim();
  // A number field holding "1e" or "4-" reports "" as its value and flags badInput.
  if (badInput) return `${spec.label} is not a number`;
  if (trimmed === "") return spec.required ? `${spec.label} is required` : "";
  const value = Number(trimmed);
  if (!Number.isFinite(value)) return `${spec.label} "${trimmed}" is not a number`;
  if (name === "max_rate_deg_s") {
    if (value <= 0) return `max rate ${value} °/s must be above 0`;
    const max = config.maxRateDegS;
    if (max !== null && value > max) return `max rate ${value} °/s is above the limit ${fmt(max, 2)} °/s`;
    return "";
  }
  const axis = name === "pitch_deg" ? "pitch" : "azimuth";
  const lo = config.limits?.[`${axis}_min_deg`];
  const hi = config.limits?.[`${axis}_max_deg`];
  if (typeof lo === "number" && value < lo) return `${axis} ${value}° is below the limit ${lo}°`;
  if (typeof hi === "number" && value > hi) return `${axis} ${value}° is above the limit ${hi}°`;
  return "";
}

export function initGoto(telemetry, config) {
  const form = $("goto-form");
  const goButton = $("goto-btn");
  const inputs = Object.fromEntries(Object.entries(FIELDS).map(([k, f]) => [k, $(f.input)]));
  const errors = Object.fromEntries(Object.entries(FIELDS).map(([k, f]) => [k, $(f.error)]));

  function validate() {
    let ok = true;
    for (const name of Object.keys(FIELDS)) {
      const input = inputs[name];
      const message = checkField(name, input.value, config, input.validity.badInput);
      // A required field nobody has typed into yet is not an error to shout about.
      const quiet = message && input.value === "" && !input.validity.badInput && !input.dataset.touched;
      showFieldError(input, errors[name], quiet ? "" : message);
      if (message) ok = false;
    }
    goButton.disabled = !ok || !telemetry.connected;
    goButton.title = telemetry.connected ? "" : "not connected to the console service";
    return ok;
  }

  // Set after an accepted go-to; the state frames tell when it has ended, and how.
  let pending = null;
  telemetry.on("link", () => validate());
  telemetry.on("state", (s) => {
    if (!pending) return;
    if (s.mode === "goto") {
      pending.seen = true;
      return;
    }
    if (!pending.seen) return;
    const { pitch, azimuth } = pending;
    pending = null;
    const off = Math.max(Math.abs(s.pitch_deg - pitch), Math.abs(s.azimuth_deg - azimuth));
    if (off <= ARRIVED_DEG) {
      showMessage("goto-msg", `arrived at pitch ${fmt(s.pitch_deg)}°, azimuth ${fmt(s.azimuth_deg)}° (mode ${s.mode})`, "ok");
    } else {
      showMessage("goto-msg", `go-to ended ${fmt(off, 2)}° short of its goal: mode ${s.mode}`, "bad");
    }
  });

  for (const input of Object.values(inputs)) {
    // Chromium fires no "input" while the text stays unparsable ("1" -> "1e"): check on keyup.
    input.addEventListener("keyup", () => validate());
    input.addEventListener("input", () => {
      input.dataset.touched = "1";
      showMessage("goto-msg", "");
      validate();
    });
  }
  config.onChange((cfg) => {
    const l = cfg.limits;
    $("goto-limits").textContent = l
      ? `limits: pitch ${l.pitch_min_deg}…${l.pitch_max_deg}°, azimuth ${l.azimuth_min_deg}…${l.azimuth_max_deg}°`
        + (cfg.maxRateDegS ? `, rate ≤ ${fmt(cfg.maxRateDegS, 2)} °/s` : "")
      : "limits: not reported by the server";
    validate();
  });

  $("stop-btn").addEventListener("click", async () => {
    try {
      await api("/stop", { method: "POST" });
      pending = null;
      showMessage("goto-msg", "stopping", "ok");
    } catch (err) {
      showMessage("goto-msg", refusal(err, "stop failed"), "bad");
    }
  });

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    for (const input of Object.values(inputs)) input.dataset.touched = "1";
    if (!validate()) return;
    const body = {
      pitch_deg: Number(inputs.pitch_deg.value),
      azimuth_deg: Number(inputs.azimuth_deg.value),
    };
    if (inputs.max_rate_deg_s.value.trim() !== "") body.max_rate_deg_s = Number(inputs.max_rate_deg_s.value);
    goButton.disabled = true;
    try {
      await api("/goto", { method: "POST", body });
      pending = { pitch: body.pitch_deg, azimuth: body.azimuth_deg, seen: false };
      showMessage("goto-msg", `going to pitch ${fmt(body.pitch_deg)}°, azimuth ${fmt(body.azimuth_deg)}°`, "ok");
    } catch (err) {
      pending = null;
      showServerRefusal(err, inputs, errors);
    } finally {
      validate();
    }
  });
  validate();
}

function showServerRefusal(err, inputs, errors) {
  if (err.status === 422 && Object.keys(err.fieldErrors).length) {
    const rest = [];
    for (const [field, message] of Object.entries(err.fieldErrors)) {
      if (inputs[field]) showFieldError(inputs[field], errors[field], message);
      else rest.push(message);
    }
    showMessage("goto-msg", rest.length ? rest.join("; ") : "refused by the server (422)", "bad");
  } else {
    showMessage("goto-msg", refusal(err), "bad");
  }
}
