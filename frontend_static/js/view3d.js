// The 3D view panel: embeds the service's viser page (a live model of the mechanism) in an
// iframe. Where it is comes from GET /api/v1/config ("viser": {"enabled", "port"}); the page is
// on the same host as the dashboard, on that port. With the view off (--no-viser) the panel
// says so. The viser page talks to the service itself; this module only places it.

import { $ } from "./dom.js";

/** The viser page's address for a config, or null when the view is off. */
export function viewerUrl(raw, loc = window.location) {
  const viser = raw?.viser;
  if (!viser?.enabled || typeof viser.port !== "number") return null;
  const host = loc.hostname.includes(":") ? `[${loc.hostname}]` : loc.hostname;
  return `${loc.protocol}//${host}:${viser.port}/`;
}

export function initView3d(config) {
  const body = $("view3d-body");
  let shown; // undefined until the first config: null (off) must still be drawn
  config.onChange((cfg) => {
    const url = viewerUrl(cfg.raw);
    if (url === shown) return;
    shown = url;
    body.replaceChildren();
    if (url === null) {
      body.className = "placeholder";
      body.textContent =
        "The 3D view is off: the service runs without its viser server (--no-viser).";
      return;
    }
    body.className = "";
    const frame = document.createElement("iframe");
    frame.id = "view3d-frame";
    frame.title = "3D view of the pedestal (viser)";
    frame.src = url;
    frame.style.cssText = "width: 100%; height: 520px; border: 0; border-radius: 6px;";
    const link = document.createElement("a");
    link.href = url;
    link.target = "_blank";
    link.rel = "noopener";
    link.textContent = `open the 3D view on its own (${url})`;
    link.style.cssText = "display: inline-block; margin-top: 6px; font-size: 0.85em;";
    body.append(frame, link);
  });
}
