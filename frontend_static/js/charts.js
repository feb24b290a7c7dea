// Live strip charts (uPlot): desired against actual pitch, desired against actual azimuth, and
// both tracking errors, fed by every state frame of the WebSocket (50 Hz).
//
// Frames go into column buffers holding the longest window the operator can pick; the charts
// redraw at most every CHART_FRAME_MS (20 a second; at the frame rate, the three charts and
// the readouts kept three quarters of a browser core busy on an idle page) and only when new
// data came in. Pause freezes the
// picture while the buffers keep filling, so resuming shows the present. A server restart
// (its clock t_s going backwards) clears the buffers.
//
// The y axes never zoom in below a minimum span (1° for the angles, 0.1° for the errors), so a
// pedestal at rest shows a flat line rather than its encoder's dither blown up to look like an
// oscillation; the y axis is as wide as its longest label ("-123.40"), measured; while the link
// is down the traces turn grey under a "stale" note.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { $ } from "./dom.js";

const MAX_WINDOW_S = 120;
const CHART_HEIGHT_PX = 170;
const CHART_FRAME_MS = 50;

const ANGLE_MIN_SPAN_DEG = 1;
const ERROR_MIN_SPAN_DEG = 0.1;

/** A y axis as wide as its longest tick label, measured in the axis font (uPlot's fixed 50 px
 *  cut "-123.40" to "123.4"). */
export function fitLabels(u, values, axisIdx, cycleNum) {
  const axis = u.axes[axisIdx];
  if (cycleNum > 1) return axis._size;
  let size = axis.ticks.size + axis.gap + 4;
  const longest = (values ?? []).reduce((a, v) => (String(v).length > a.length ? String(v) : a), "");
  if (longest) {
    u.ctx.font = axis.font[0];
    size += u.ctx.measureText(longest).width / devicePixelRatio;
  }
  return Math.ceil(size);
}

/** A y range at least `minSpan` wide, centred on the data's own range. */
export function rangeWithMinSpan(minSpan) {
  return (u, min, max) => {
    if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) {
      return [-minSpan / 2, minSpan / 2];
    }
    const pad = (max - min) * 0.05;
    let lo = min - pad;
    let hi = max + pad;
    if (hi - lo < minSpan) {
      const mid = (min + max) / 2;
      lo = mid - minSpan / 2;
      hi = mid + minSpan / 2;
    }
    return [lo, hi];
  };
}

const AXIS = { stroke: "#8a96a6", grid: { stroke: "#2c3542", width: 1 }, ticks: { stroke: "#2c3542" } };

/** Column buffers: t, desired/actual pitch, desired/actual azimuth, both errors. */
class Columns {
  constructor() {
    this.clear();
  }

  clear() {
    this.t = [];
    this.pitchDesired = [];
    this.pitch = [];
    this.azimuthDesired = [];
    this.azimuth = [];
    this.pitchError = [];
    this.azimuthError = [];
  }

  get all() {
    return [this.t, this.pitchDesired, this.pitch, this.azimuthDesired, this.azimuth,
      this.pitchError, this.azimuthError];
  }

  push(s) {
    const num = (v) => (typeof v === "number" && Number.isFinite(v) ? v : null);
    this.t.push(s.t_s);
    this.pitchDesired.push(num(s.target?.pitch_deg));
    this.pitch.push(num(s.pitch_deg));
    this.azimuthDesired.push(num(s.target?.azimuth_deg));
    this.azimuth.push(num(s.azimuth_deg));
    this.pitchError.push(num(s.error?.pitch_deg));
    this.azimuthError.push(num(s.error?.azimuth_deg));
  }

  /** Drop samples older than the longest window, in chunks so it costs little per frame. */
  trim() {
    const n = this.t.length;
    if (n < 2) return;
    const cutoff = this.t[n - 1] - MAX_WINDOW_S;
    if (this.t[0] >= cutoff - 10) return;
    const start = firstAtOrAfter(this.t, cutoff);
    for (const col of this.all) col.splice(0, start);
  }

  /** The columns from time `t0` on, as arrays uPlot can take. */
  since(t0) {
    const start = firstAtOrAfter(this.t, t0);
    return this.all.map((col) => col.slice(start));
  }
}

function firstAtOrAfter(sorted, value) {
  let lo = 0;
  let hi = sorted.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (sorted[mid] < value) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

function makeChart(container, title, series, windowRef, minSpan) {
  const opts = {
    title,
    width: Math.max(200, container.clientWidth),
    height: CHART_HEIGHT_PX,
    pxAlign: false,
    cursor: { drag: { x: false, y: false } },
    legend: { live: false },
    scales: {
      x: { time: false, range: (u, min, max) => [max - windowRef.seconds, max] },
      y: { auto: true, range: rangeWithMinSpan(minSpan) },
    },
    axes: [{ ...AXIS, label: "t (s)", labelSize: 18 }, { ...AXIS, size: fitLabels }],
    series: [{ label: "t" }, ...series],
  };
  const chart = new uPlot(opts, [[], ...series.map(() => [])], container);
  new ResizeObserver(() => {
    const width = Math.max(200, container.clientWidth);
    if (width !== chart.width) chart.setSize({ width, height: CHART_HEIGHT_PX });
  }).observe(container);
  return chart;
}

export function initCharts(telemetry) {
  const windowSelect = $("chart-window");
  const pauseButton = $("chart-pause");
  const windowRef = { seconds: Number(windowSelect.value) };
  const columns = new Columns();
  let dirty = false;
  let paused = false;

  const line = (label, stroke, dash, width = 1.5) => ({ label, stroke, width, dash, spanGaps: false });
  // Actual first and wider, desired dashed on top: where they coincide both stay visible.
  const pitchChart = makeChart($("chart-pitch"), "Pitch (°)", [
    line("actual", "#4aa3ff", undefined, 3), line("desired", "#f0b429", [5, 5]),
  ], windowRef, ANGLE_MIN_SPAN_DEG);
  const azimuthChart = makeChart($("chart-azimuth"), "Azimuth (°)", [
    line("actual", "#4aa3ff", undefined, 3), line("desired", "#f0b429", [5, 5]),
  ], windowRef, ANGLE_MIN_SPAN_DEG);
  const errorChart = makeChart($("chart-error"), "Tracking error (°)", [
    line("pitch", "#ff7b72"), line("azimuth", "#a5d6ff"),
  ], windowRef, ERROR_MIN_SPAN_DEG);

  telemetry.on("state", (s) => {
    if (typeof s.t_s !== "number") return;
    const n = columns.t.length;
    if (n > 0 && s.t_s < columns.t[n - 1]) columns.clear();
    if (n > 0 && s.t_s === columns.t[n - 1]) return;
    columns.push(s);
    columns.trim();
    dirty = true;
  });

  let drawnAt = -Infinity;
  function draw(now) {
    requestAnimationFrame(draw);
    if (!dirty || paused || columns.t.length === 0 || now - drawnAt < CHART_FRAME_MS) return;
    dirty = false;
    drawnAt = now;
    const tEnd = columns.t[columns.t.length - 1];
    const [t, pd, p, ad, a, pe, ae] = columns.since(tEnd - windowRef.seconds);
    pitchChart.setData([t, p, pd]);
    azimuthChart.setData([t, a, ad]);
    errorChart.setData([t, pe, ae]);
  }
  requestAnimationFrame(draw);

  windowSelect.addEventListener("change", () => {
    windowRef.seconds = Number(windowSelect.value);
    dirty = true;
  });
  pauseButton.addEventListener("click", () => {
    paused = !paused;
    pauseButton.setAttribute("aria-pressed", String(paused));
    pauseButton.textContent = paused ? "Resume ▶" : "Pause";
    $("charts-paused").hidden = !paused;
    dirty = true;
  });
  telemetry.on("link", ({ connected }) => {
    $("charts-stale").hidden = connected;
  });
  return { pitch: pitchChart, azimuth: azimuthChart, error: errorChart };
}
