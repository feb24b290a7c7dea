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

/** Show a message line: kind is "ok", "bad" or "" (neutral). */
export function showMessage(id, text, kind = "") {
  const el = $(id);
  el.textContent = text;
  el.classList.toggle("ok", kind === "ok");
  el.classList.toggle("bad", kind === "bad");
}

/** Show (or clear, with "") the error beside a form field. */
export function showFieldError(input, errorEl, text) {
  errorEl.textContent = text;
  if (text) input.setAttribute("aria-invalid", "true");
  else input.removeAttribute("aria-invalid");
}
