// Jog: press-and-hold buttons and the arrow keys (up/down: pitch, left/right: azimuth) at the
// rate the operator sets.
//
// While anything is held the jog command is resent every RESEND_MS over the WebSocket, well
// inside the API's 0.5 s dead-man, so the motion lasts exactly as long as the hold. Releasing,
// the page losing focus or becoming hidden, and the link dropping all end the hold and send a
// stop; if the stop cannot be delivered the dead-man stops the pedestal within 0.5 s.
//
// The arrow keys jog wherever the focus is except in a field being typed into (text, number):
// a slider, a select or a radio button that has the focus does not take them (the rate or the
// chart window changing silently was worse than useless). A pad button with the focus also
// jogs while Space or Enter is held, and a key's hold lights its pad button. Jogging into the
// envelope's edge says so.

import { api } from "./api.js";
import { $, showMessage } from "./dom.js";

const RESEND_MS = 150;

const KEYS = {
  ArrowUp: ["pitch", 1],
  ArrowDown: ["pitch", -1],
  ArrowRight: ["azimuth", 1],
  ArrowLeft: ["azimuth", -1],
};

/** The pad button each arrow key stands for. */
const KEY_BUTTONS = {
  ArrowUp: "jog-pitch-up", ArrowDown: "jog-pitch-down", ArrowRight: "jog-az-cw", ArrowLeft: "jog-az-ccw",
};
const HOLD_KEYS = new Set([" ", "Enter"]);
const TEXT_INPUTS = new Set(["text", "number", "search", "email", "url", "tel", "password"]);
/** How close to the envelope's edge a jog counts as having run into it. */
const EDGE_DEG = 0.05;

/** True when the arrow keys belong to the element: one being typed into. */
function typingInto(target) {
  if (!(target instanceof HTMLElement)) return false;
  if (target.isContentEditable || target.tagName === "TEXTAREA") return true;
  return target.tagName === "INPUT" && TEXT_INPUTS.has(target.type);
}

export function initJog(telemetry, config) {
  const rateInput = $("jog-rate");
  const rateOut = $("jog-rate-out");
  const buttons = [...document.querySelectorAll("button.jog")];
  /** source ("key:ArrowUp", "button:jog-az-cw") -> [axis, sign] */
  const held = new Map();
  let timer = null;
  let lastSendAt = 0;

  const showRate = () => { rateOut.textContent = `${Number(rateInput.value).toFixed(1)} °/s`; };
  rateInput.addEventListener("input", () => {
    showRate();
    if (held.size) sendJog();
  });
  config.onChange((cfg) => {
    const max = cfg.maxRateDegS;
    if (typeof max === "number" && max > 0) {
      rateInput.max = String(max);
      if (Number(rateInput.value) > max) rateInput.value = String(max);
      showRate();
    }
  });
  showRate();

  function rates() {
    const rate = Number(rateInput.value);
    let pitch = 0;
    let azimuth = 0;
    for (const [axis, sign] of held.values()) {
      if (axis === "pitch") pitch += sign;
      else azimuth += sign;
    }
    return { pitch_rate_deg_s: Math.sign(pitch) * rate, azimuth_rate_deg_s: Math.sign(azimuth) * rate };
  }

  function sendJog() {
    const message = { type: "jog", ...rates() };
    lastSendAt = performance.now();
    if (!telemetry.send(message)) {
      const { type, ...body } = message;
      api("/jog", { method: "POST", body }).catch((err) => showMessage("jog-msg", err.message, "bad"));
    }
  }

  function press(source, axis, sign) {
    if (held.has(source)) return;
    held.set(source, [axis, sign]);
    showMessage("jog-msg", "");
    sendJog();
    if (timer === null) timer = setInterval(sendJog, RESEND_MS);
    renderHeld();
  }

  function release(source) {
    if (!held.delete(source)) return;
    if (held.size) {
      sendJog();
    } else {
      endHold();
    }
    renderHeld();
  }

  /** End every hold and ask for a stop. */
  function releaseAll() {
    if (!held.size) return;
    held.clear();
    endHold();
    renderHeld();
  }

  function endHold() {
    clearInterval(timer);
    timer = null;
    if (!telemetry.send({ type: "stop" })) {
      api("/stop", { method: "POST" }).catch(() => {
        // Unreachable server: the API's dead-man stops the jog within 0.5 s by itself.
      });
    }
  }

  function renderHeld() {
    const lit = new Set();
    for (const source of held.keys()) {
      const [kind, name] = source.split(":");
      lit.add(kind === "key" ? KEY_BUTTONS[name] : name);
    }
    for (const button of buttons) button.classList.toggle("held", lit.has(button.id));
  }

  for (const button of buttons) {
    const source = `button:${button.id}`;
    const axis = button.dataset.axis;
    const sign = Number(button.dataset.sign);
    button.addEventListener("pointerdown", (event) => {
      if (event.button !== 0) return;
      button.setPointerCapture(event.pointerId);
      press(source, axis, sign);
    });
    for (const type of ["pointerup", "pointercancel", "lostpointercapture"]) {
      button.addEventListener(type, () => release(source));
    }
    button.addEventListener("contextmenu", (event) => event.preventDefault());
    button.addEventListener("keydown", (event) => {
      if (!HOLD_KEYS.has(event.key)) return;
      event.preventDefault();
      if (!event.repeat) press(source, axis, sign);
    });
    button.addEventListener("keyup", (event) => {
      if (HOLD_KEYS.has(event.key)) release(source);
    });
    button.addEventListener("blur", () => release(source));
  }

  window.addEventListener("keydown", (event) => {
    const mapping = KEYS[event.key];
    if (!mapping || typingInto(event.target) || event.altKey || event.ctrlKey || event.metaKey) return;
    event.preventDefault();
    // Only the first keydown starts a hold: auto-repeat must not restart a jog that an estop,
    // a blur or a lost link has ended while the key stayed down.
    if (!event.repeat) press(`key:${event.key}`, ...mapping);
  });
  window.addEventListener("keyup", (event) => {
    if (KEYS[event.key]) release(`key:${event.key}`);
  });
  window.addEventListener("blur", releaseAll);
  document.addEventListener("visibilitychange", () => {
    if (document.hidden) releaseAll();
  });
  /** Forget every hold without sending anything (no link, or the machine is stopped). */
  function dropHolds() {
    held.clear();
    clearInterval(timer);
    timer = null;
    renderHeld();
  }
  telemetry.on("link", ({ connected }) => {
    if (!connected) dropHolds();
  });
  telemetry.on("state", (s) => {
    // An estop or a fault ends the hold: the operator must release and press again.
    if (held.size && (s.mode === "estop" || s.mode === "fault")) {
      dropHolds();
      showMessage("jog-msg", `jog ended: ${s.mode}`, "bad");
    }
    if (held.size && s.mode === "jog") {
      const edge = edgeReached(s, rates(), config.limits);
      if (edge && $("jog-msg").textContent !== edge) showMessage("jog-msg", edge, "bad");
    }
  });
  telemetry.on("reply", (message) => {
    if (message.type === "error" && performance.now() - lastSendAt < 1000) {
      showMessage("jog-msg", `${message.status ?? ""} ${message.detail ?? ""}`.trim(), "bad");
    }
  });
}

/** "pitch stopped at its limit 90°" when a jog pushes an axis against the envelope's edge. */
export function edgeReached(state, rates, limits) {
  if (!limits) return "";
  for (const axis of ["pitch", "azimuth"]) {
    const rate = rates[`${axis}_rate_deg_s`];
    const value = state[`${axis}_deg`];
    const lo = limits[`${axis}_min_deg`];
    const hi = limits[`${axis}_max_deg`];
    if (rate > 0 && typeof hi === "number" && value >= hi - EDGE_DEG) {
      return `${axis} stopped at its upper limit ${hi}°: jog the other way`;
    }
    if (rate < 0 && typeof lo === "number" && value <= lo + EDGE_DEG) {
      return `${axis} stopped at its lower limit ${lo}°: jog the other way`;
    }
  }
  return "";
}
