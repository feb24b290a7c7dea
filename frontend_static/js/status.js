// The always-visible part of the page: connection and board link status, mode, faults, the
// estop button (and its key, Escape), reset, the attitude and motor readouts and loop health.
//
// While the telemetry link is down every readout is blanked ("—") and the banner says so: the
// page never shows a number the server has not just sent. A latched estop gets a banner of its
// own with the Reset to press; after a reset a notice says that the motors are still off
// (mode idle) and the refusals the estop caused are cleared.

import { api } from "./api.js";
import { $, clearStaleRefusals, fmt, refusal, setText } from "./dom.js";

export const ESTOP_KEY = "Escape";

const READOUT_IDS = [
  "ro-pitch", "ro-azimuth", "ro-pitch-target", "ro-azimuth-target", "ro-pitch-error",
  "ro-azimuth-error", "ro-pitch-togo", "ro-azimuth-togo", "ro-theta1", "ro-theta2", "ro-speed1", "ro-speed2", "ro-speed1-ref",
  "ro-speed2-ref", "ro-voltage1", "ro-voltage2", "hl-rate", "hl-p99", "hl-overruns",
  "hl-link-errors", "hl-controller", "link-text", "mode-text", "mini-pitch", "mini-azimuth",
];

export function initStatus(telemetry) {
  const estopButton = $("estop-btn");
  const resetButton = $("reset-btn");

  estopButton.addEventListener("click", () => estop(telemetry));
  const reset = async () => {
    try {
      await api("/reset", { method: "POST" });
    } catch (err) {
      showFaultNote(refusal(err, "reset refused"));
    }
  };
  resetButton.addEventListener("click", reset);
  $("estop-banner-reset").addEventListener("click", reset);
  // Capture phase, so the key works whatever has the focus (an input, a button, the page).
  window.addEventListener("keydown", (event) => {
    if (event.key === ESTOP_KEY) {
      event.preventDefault();
      estop(telemetry);
    }
  }, { capture: true });

  let lastMode = null;
  telemetry.on("view", renderState);
  telemetry.on("state", (s) => {
    renderLatch(lastMode, s.mode);
    lastMode = s.mode;
  });
  telemetry.on("link", (link) => {
    if (!link.connected) lastMode = null;
    renderLink(link);
  });
  telemetry.on("connected", () => {
    // What failed while the server was away is not true of the server that answers now.
    clearStaleRefusals((text) => text.includes("no answer from the console service"));
  });
  renderLink({ connected: false, attempt: 0, reason: "" });
}

/** Estop over both roads at once: the socket is quicker, REST works without it. */
export function estop(telemetry) {
  telemetry.send({ type: "estop" });
  api("/estop", { method: "POST" }).catch((err) => {
    showFaultNote(refusal(err, "estop over HTTP failed"));
  });
}

let noticeTimer = null;

/** A short-lived line under the status bar (green): what just happened. */
export function showNotice(text) {
  const el = $("notice");
  el.textContent = text;
  el.hidden = false;
  clearTimeout(noticeTimer);
  noticeTimer = setTimeout(() => { el.hidden = true; }, 8000);
}

/** The estop banner while the latch holds; leaving it says where the machine is now. */
function renderLatch(before, mode) {
  const latched = mode === "estop" || mode === "fault";
  const banner = $("estop-banner");
  banner.hidden = !latched;
  const words = mode === "fault"
    ? "FAULT latched: both motors are off."
    : "ESTOP latched: both motors are off.";
  const bold = banner.querySelector("b");
  if (bold.textContent !== words) bold.textContent = words;
  if ((before === "estop" || before === "fault") && !latched) {
    clearStaleRefusals((text) => /estop is latched|in fault/.test(text));
    showNotice(`${before} cleared: mode ${mode}${mode === "idle" ? ", motors off" : ""}. `
      + "Nothing moves until you command a jog, a go-to or a trajectory.");
  }
}

/** How healthy the loop is: "ok", "warn" (period p99 above 1.5 periods) or "bad" (above 3). */
export function loopHealth(loop) {
  if (typeof loop?.rate_hz !== "number" || typeof loop.period_p99_ms !== "number") return "unknown";
  const periodMs = 1000 / loop.rate_hz;
  if (loop.period_p99_ms > 3 * periodMs) return "bad";
  if (loop.period_p99_ms > 1.5 * periodMs) return "warn";
  return "ok";
}

/** The rate the loop achieves (from its median period) against the one configured. */
export function rateText(loop) {
  if (typeof loop?.rate_hz !== "number") return "—";
  const achieved = loop.period_p50_ms > 0 ? ` · ${fmt(1000 / loop.period_p50_ms, 1)} achieved` : "";
  return `${fmt(loop.rate_hz, 0)} Hz set${achieved}`;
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
  $("estop-banner").hidden = true;
}

function blankReadouts() {
  for (const id of READOUT_IDS) setText(id, "—");
  setText("link-text", "board: —");
  $("link-status").dataset.state = "unknown";
  $("mode").dataset.mode = "unknown";
  $("hl-p99").dataset.level = "unknown";
  renderFaults([]);
}

function renderState(s) {
  setText("ro-pitch", fmt(s.pitch_deg, 2));
  setText("ro-azimuth", fmt(s.azimuth_deg, 2));
  setText("mini-pitch", fmt(s.pitch_deg, 2));
  setText("mini-azimuth", fmt(s.azimuth_deg, 2));
  // The goal of a goto when there is one, else the reference being tracked (a trajectory's),
  // and how far there is still to go; apart from it, the tracking error (desired minus actual
  // now, which is small along a goto's ramp however far the goal is).
  const aim = s.goal ?? s.target;
  for (const axis of ["pitch", "azimuth"]) {
    setText(`ro-${axis}-target`, aim ? `${fmt(aim[`${axis}_deg`], 2)}°` : "none");
    setText(`ro-${axis}-togo`, aim ? `${fmt(aim[`${axis}_deg`] - s[`${axis}_deg`], 2)}°` : "—");
    setText(`ro-${axis}-error`, s.error ? `${fmt(s.error[`${axis}_deg`], 3)}°` : "—");
  }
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
  setText("hl-rate", rateText(loop));
  setText("hl-p99", `${fmt(loop.period_p99_ms, 2)} ms`);
  $("hl-p99").dataset.level = loopHealth(loop);
  setText("hl-overruns", loop.overruns !== undefined ? String(loop.overruns) : "—");
  setText("hl-link-errors", link.errors !== undefined ? String(link.errors) : "—");
  setText("hl-controller", s.controller?.mode ?? "—");
}
