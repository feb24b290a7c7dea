// The always-visible part of the page: connection and board link status, mode, faults, the
// estop button (and its key, Escape), reset, the attitude and motor readouts and loop health.
//
// While the telemetry link is down every readout is blanked ("—") and the banner says so: the
// page never shows a number the server has not just sent.

import { api } from "./api.js";
import { $, fmt, setText } from "./dom.js";

export const ESTOP_KEY = "Escape";

const READOUT_IDS = [
  "ro-pitch", "ro-azimuth", "ro-pitch-target", "ro-azimuth-target", "ro-pitch-error",
  "ro-azimuth-error", "ro-theta1", "ro-theta2", "ro-speed1", "ro-speed2", "ro-speed1-ref",
  "ro-speed2-ref", "ro-voltage1", "ro-voltage2", "hl-rate", "hl-p99", "hl-overruns",
  "hl-link-errors", "hl-controller", "link-text", "mode-text",
];

export function initStatus(telemetry) {
  const estopButton = $("estop-btn");
  const resetButton = $("reset-btn");

  estopButton.addEventListener("click", () => estop(telemetry));
  resetButton.addEventListener("click", async () => {
    try {
      await api("/reset", { method: "POST" });
    } catch (err) {
      showFaultNote(`reset refused: ${err.message}`);
    }
  });
  // Capture phase, so the key works whatever has the focus (an input, a button, the page).
  window.addEventListener("keydown", (event) => {
    if (event.key === ESTOP_KEY) {
      event.preventDefault();
      estop(telemetry);
    }
  }, { capture: true });

  telemetry.on("state", renderState);
  telemetry.on("link", renderLink);
  renderLink({ connected: false, attempt: 0, reason: "" });
}

/** Estop over both roads at once: the socket is quicker, REST works without it. */
function estop(telemetry) {
  telemetry.send({ type: "estop" });
  api("/estop", { method: "POST" }).catch((err) => {
    showFaultNote(`estop over HTTP failed: ${err.message}`);
  });
}

let faultNote = "";
let faultNoteTimer = null;
let lastFaults = [];

/** A short-lived note in the faults area (a refused reset, a failed estop request). */
function showFaultNote(text) {
  faultNote = text;
  clearTimeout(faultNoteTimer);
  faultNoteTimer = setTimeout(() => {
    faultNote = "";
    renderFaults(lastFaults);
  }, 6000);
  renderFaults(lastFaults);
}

function renderFaults(faults) {
  lastFaults = faults;
  const box = $("faults");
  const items = [...faults];
  if (faultNote) items.push(faultNote);
  const key = items.join("\u0000");
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.replaceChildren(...items.map((text) => {
    const span = document.createElement("span");
    span.className = "fault";
    span.textContent = text;
    return span;
  }));
}

function renderLink({ connected, attempt, reason, retryInMs }) {
  const pill = $("conn-status");
  const banner = $("banner");
  document.body.classList.toggle("disconnected", !connected);
  if (connected) {
    pill.dataset.state = "ok";
    setText("conn-text", "connected");
    banner.hidden = true;
    return;
  }
  pill.dataset.state = attempt <= 1 ? "connecting" : "bad";
  setText("conn-text", attempt <= 1 ? "connecting…" : "disconnected");
  banner.hidden = attempt <= 1 && !reason;
  const retry = retryInMs ? ` next try in ${(retryInMs / 1000).toFixed(1)} s` : "";
  setText("banner-text", `Reconnecting (attempt ${attempt})…${retry}${reason ? ` — ${reason}` : ""}.`);
  blankReadouts();
}

function blankReadouts() {
  for (const id of READOUT_IDS) setText(id, "—");
  setText("link-text", "board: —");
  $("link-status").dataset.state = "unknown";
  $("mode").dataset.mode = "unknown";
  renderFaults([]);
}

function renderState(s) {
  setText("ro-pitch", fmt(s.pitch_deg, 2));
  setText("ro-azimuth", fmt(s.azimuth_deg, 2));
  // The goal of a goto when there is one, else the reference being tracked (a trajectory's).
  const aim = s.goal ?? s.target;
  setText("ro-pitch-target", aim ? `${fmt(aim.pitch_deg, 2)}°` : "none");
  setText("ro-azimuth-target", aim ? `${fmt(aim.azimuth_deg, 2)}°` : "none");
  setText("ro-pitch-error", s.error ? `${fmt(s.error.pitch_deg, 3)}°` : "—");
  setText("ro-azimuth-error", s.error ? `${fmt(s.error.azimuth_deg, 3)}°` : "—");
  setText("ro-theta1", `${fmt(s.theta1_deg, 2)}°`);
  setText("ro-theta2", `${fmt(s.theta2_deg, 2)}°`);
  const m = s.motors ?? {};
  setText("ro-speed1", fmt(m.speed1_deg_s, 2));
  setText("ro-speed2", fmt(m.speed2_deg_s, 2));
  setText("ro-speed1-ref", fmt(m.speed1_ref_deg_s, 2));
  setText("ro-speed2-ref", fmt(m.speed2_ref_deg_s, 2));
  setText("ro-voltage1", fmt(m.voltage1_v, 2));
  setText("ro-voltage2", fmt(m.voltage2_v, 2));

  const modePill = $("mode");
  modePill.dataset.mode = s.mode ?? "unknown";
  setText("mode-text", s.mode ?? "—");
  renderFaults(Array.isArray(s.faults) ? s.faults.map(String) : []);

  const link = s.link ?? {};
  const linkPill = $("link-status");
  linkPill.dataset.state = link.connected ? "ok" : "bad";
  const rtt = typeof link.rtt_ms === "number" ? ` · ${fmt(link.rtt_ms, 1)} ms` : "";
  setText("link-text", `board ${link.board ?? "?"}: ${link.connected ? "linked" : "NO LINK"}${rtt}`);

  const loop = s.loop ?? {};
  setText("hl-rate", loop.rate_hz !== undefined ? `${loop.rate_hz} Hz` : "—");
  setText("hl-p99", `${fmt(loop.period_p99_ms, 2)} ms`);
  setText("hl-overruns", loop.overruns !== undefined ? String(loop.overruns) : "—");
  setText("hl-link-errors", link.errors !== undefined ? String(link.errors) : "—");
  setText("hl-controller", s.controller?.mode ?? "—");
}
