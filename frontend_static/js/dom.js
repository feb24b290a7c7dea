// Small DOM helpers shared by the dashboard's modules: element lookup, number formatting and
// the message lines under forms.

export const $ = (id) => {
  const el = document.getElementById(id);
  if (!el) throw new Error(`dashboard: no element #${id}`);
  return el;
};

/** A number with fixed decimals, or an em dash when there is none. */
export function fmt(value, digits = 2) {
  if (typeof value !== "number" || !Number.isFinite(value)) return "—";
  const text = value.toFixed(digits);
  // No "-0.00": a value that rounds to zero is shown as zero.
  return Number(text) === 0 ? (0).toFixed(digits) : text;
}

/** Seconds as m:ss (or h:mm:ss). */
export function fmtDuration(seconds) {
  if (typeof seconds !== "number" || !Number.isFinite(seconds)) return "—";
  const s = Math.max(0, Math.round(seconds));
  const h = Math.floor(s / 3600);
  const m = Math.floor((s % 3600) / 60);
  const ss = String(s % 60).padStart(2, "0");
  return h > 0 ? `${h}:${String(m).padStart(2, "0")}:${ss}` : `${m}:${ss}`;
}

export function setText(id, text) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
}

/** A server's or the browser's words as an operator reads them: the API's own advice
 *  ("POST /api/v1/reset") becomes the button to press, a browser's "Failed to fetch" says
 *  what it means. */
export function operatorText(text) {
  return String(text)
    .replaceAll("POST /api/v1/reset", "press Reset")
    .replaceAll("POST /api/v1/stop first", "press Stop first")
    .replace(/Failed to fetch|NetworkError when attempting to fetch resource\.?|Load failed/g,
      "no answer from the console service (disconnected?)");
}

/** A refusal from `api()` as one line: the server's message, then its status, said once
 *  ("goto refused: estop is latched; press Reset (409)"), or that the server is unreachable. */
export function refusal(err, what = "refused") {
  if (err?.status === undefined) return `${what}: ${operatorText(err?.message ?? err)}`;
  const message = operatorText(err.message);
  const prefix = /\brefused\b/.test(message) ? "" : `${what}: `;
  return `${prefix}${message} (${err.status})`;
}

/** Show a message line: kind is "ok", "bad" or "" (neutral). */
export function showMessage(id, text, kind = "") {
  const el = $(id);
  el.textContent = operatorText(text);
  el.classList.toggle("ok", kind === "ok");
  el.classList.toggle("bad", kind === "bad");
}

/** Clear every refusal on the page that `stale(text)` says no longer holds (after a reset,
 *  after a reconnection): an old "estop is latched" must not outlive the estop. */
export function clearStaleRefusals(stale) {
  for (const el of document.querySelectorAll(".msg.bad, .field-error")) {
    if (el.textContent && stale(el.textContent)) {
      el.textContent = "";
      el.classList.remove("bad");
    }
  }
}

/** Show (or clear, with "") the error beside a form field. */
export function showFieldError(input, errorEl, text) {
  errorEl.textContent = text;
  if (text) input.setAttribute("aria-invalid", "true");
  else input.removeAttribute("aria-invalid");
}
