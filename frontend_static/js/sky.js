// Where the dish points, at a glance: a small sky plot beside the digits (as Gpredict's rotator
// controller and a telescope mount's INDI/ASCOM client show it). North up, east right, the
// horizon at the rim and the zenith (pitch 90°) at the centre; the dish is the blue dot, the
// goal or reference it is driven to the amber ring, and the last 30 s leave a faint trail.

import { $ } from "./dom.js";
import { drawSkyGrid, polarXY } from "./passes.js";

const TRAIL_S = 30;

export function initSky(telemetry) {
  const canvas = $("sky");
  const ctx = canvas.getContext("2d");
  const trail = [];
  let latest = null;
  let dirty = true;

  function draw() {
    requestAnimationFrame(draw);
    if (!dirty) return;
    dirty = false;
    const size = canvas.width;
    drawSkyGrid(ctx, size, { labelColour: "#8a96a6", font: "10px system-ui, sans-serif" });
    if (!latest) return;
    ctx.fillStyle = "rgba(74, 163, 255, 0.35)";
    for (const [az, el] of trail) {
      const [x, y] = polarXY(az, el, size);
      ctx.fillRect(x - 1, y - 1, 2, 2);
    }
    const aim = latest.goal ?? latest.target;
    if (aim) {
      const [x, y] = polarXY(aim.azimuth_deg, aim.pitch_deg, size);
      ctx.strokeStyle = "#f0b429";
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.arc(x, y, 6, 0, 2 * Math.PI);
      ctx.stroke();
    }
    const [x, y] = polarXY(latest.azimuth_deg, latest.pitch_deg, size);
    ctx.fillStyle = "#4aa3ff";
    ctx.beginPath();
    ctx.arc(x, y, 4.5, 0, 2 * Math.PI);
    ctx.fill();
  }
  requestAnimationFrame(draw);

  telemetry.on("state", (s) => {
    if (!Number.isFinite(s.pitch_deg) || !Number.isFinite(s.azimuth_deg)) return;
    latest = s;
    trail.push([s.azimuth_deg, s.pitch_deg, s.t_s]);
    while (trail.length && (trail[0][2] < s.t_s - TRAIL_S || trail[0][2] > s.t_s)) trail.shift();
  });
  // drawn at the readouts' pace (telemetry.js VIEW_MS), from the newest frame
  telemetry.on("view", (s) => {
    if (latest === null) return;
    canvas.dataset.azimuthDeg = String(latest.azimuth_deg);
    canvas.dataset.pitchDeg = String(latest.pitch_deg);
    dirty = true;
  });
  telemetry.on("link", ({ connected }) => {
    if (connected) return;
    latest = null; // nothing stale: the plot keeps its grid only
    trail.length = 0;
    dirty = true;
  });
}
