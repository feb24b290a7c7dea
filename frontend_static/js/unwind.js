// A forced azimuth unwind (state.unwind, set when a rotctld client's P crosses the envelope's
// edge): the pedestal turns the long way round and is off target until it ends. Shown as one
// note in the status bar with the turn and the time left; hidden otherwise.

import { $ } from "./dom.js";

export function initUnwind(telemetry) {
  const note = $("unwind-note");
  telemetry.on("state", (state) => {
    const u = state.unwind;
    if (!u) {
      note.hidden = true;
      return;
    }
    const way = u.turn_deg > 0 ? "clockwise" : "counter-clockwise";
    note.textContent = `unwinding ${Math.abs(u.turn_deg).toFixed(0)}° ${way} ` +
      `(${u.from_azimuth_deg.toFixed(1)}° → ${u.to_azimuth_deg.toFixed(1)}°, short way ` +
      `${u.short_way_deg.toFixed(1)}° leaves the envelope): ` +
      `${u.remaining_s.toFixed(0)} s of ${u.expected_duration_s.toFixed(0)} s left`;
    note.hidden = false;
  });
  telemetry.on("link", (link) => {
    if (!link.connected) note.hidden = true;
  });
}
