// The 3D view panel: embeds the service's viser view (a live model of the mechanism) in an
// iframe. The viser server runs on its own port (GET /api/v1/config: "viser": {"enabled",
// "port", "pixel_ratio"}); its browser client is served by the console at /view3d/ (the same
// origin as this page) and pointed at that port with viser's ?websocket= parameter. Being
// same-origin is what lets the dashboard hear the keys pressed while the view has the focus:
// Escape (the estop) and the arrow keys are passed on to this page's own handlers, and the
// frame losing the focus ends a held jog as the page losing it does.
//
// Like every readout, the view is marked stale while the console's link is down. Once the link
// is back the view is loaded again if its server is another one (GET /config's viser.instance
// changed: the service restarted), so it never shows a pose from before a restart; after a
// mere drop of this page's link the same viser server is still there, its client kept its own
// connection, and the view stays as it is (reloading it took the focus and ended a held jog).

import { $ } from "./dom.js";

export const CLIENT_PATH = "/view3d/";
/** Keys the dashboard acts on wherever the focus is: the estop and the jog arrows. */
const PASSED_KEYS = new Set(["Escape", "ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight"]);

/** The viser client's address for a config, or null when the view is off. */
export function viewerUrl(raw, loc = window.location) {
  const viser = raw?.viser;
  if (!viser?.enabled || typeof viser.port !== "number") return null;
  const host = loc.hostname.includes(":") ? `[${loc.hostname}]` : loc.hostname;
  const scheme = loc.protocol === "https:" ? "wss:" : "ws:";
  // viser's fixedDpr: the setting viser_pixel_ratio, for a console PC without a GPU
  const ratio = typeof viser.pixel_ratio === "number" ? `&fixedDpr=${viser.pixel_ratio}` : "";
  return `${CLIENT_PATH}?websocket=${scheme}//${host}:${viser.port}&darkMode${ratio}`;
}

/** Re-dispatch the frame's key events on this window; the frame's own default (viser's
 *  camera keys) is cancelled when a handler here took the key. */
function passKeys(frame) {
  const inner = frame.contentWindow;
  const forward = (event) => {
    if (!PASSED_KEYS.has(event.key)) return;
    const copy = new KeyboardEvent(event.type, {
      key: event.key, code: event.code, repeat: event.repeat, altKey: event.altKey,
      ctrlKey: event.ctrlKey, metaKey: event.metaKey, shiftKey: event.shiftKey, cancelable: true,
    });
    if (!window.dispatchEvent(copy)) {
      event.preventDefault();
      event.stopPropagation();
    }
  };
  inner.addEventListener("keydown", forward, { capture: true });
  inner.addEventListener("keyup", forward, { capture: true });
  // The focus leaving the frame for another window: end a held jog, as jog.js does on blur.
  inner.addEventListener("blur", () => window.dispatchEvent(new Event("blur")));
}

export function initView3d(config, telemetry) {
  const body = $("view3d-body");
  const card = $("view3d");
  let shown; // undefined until the first config: null (off) must still be drawn
  let shownInstance = null; // the viser server run the frame shows (GET /config viser.instance)
  let stale = false;
  let loads = 0; // pages loaded into the view since this page opened (a reload counts)

  function markStale(on) {
    stale = on;
    card.dataset.stale = String(on);
    $("view3d-stale").hidden = !on;
  }

  function mount(url) {
    shown = url;
    body.replaceChildren();
    if (url === null) {
      body.className = "placeholder";
      body.textContent =
        "The 3D view is off: the service runs without its viser server (--no-viser).";
      markStale(false);
      return;
    }
    body.className = "view3d-body";
    const frame = document.createElement("iframe");
    frame.id = "view3d-frame";
    frame.title = "3D view of the pedestal (viser)";
    frame.dataset.loads = String(loads);
    frame.addEventListener("load", () => {
      loads += 1;
      frame.dataset.loads = String(loads);
      try {
        passKeys(frame);
      } catch (err) {
        console.warn("3D view: cannot listen to its keys", err);
      }
      if (telemetry.connected) markStale(false);
    });
    frame.src = url;
    const link = document.createElement("a");
    link.href = url;
    link.target = "_blank";
    link.rel = "noopener";
    link.className = "view3d-link";
    link.textContent = "open the 3D view on its own";
    body.append(frame, link);
  }

  config.onChange((cfg) => {
    const url = viewerUrl(cfg.raw);
    const instance = cfg.raw?.viser?.instance ?? null;
    // A restarted service is a new viser server, even at the same address: nothing from the
    // old one may stay on show. The same server after a drop of this page's link: keep it.
    if (url === shown && instance === shownInstance) {
      if (stale && telemetry.connected) markStale(false);
      return;
    }
    shownInstance = instance;
    mount(url);
  });
  telemetry.on("link", ({ connected }) => {
    if (!connected && shown) markStale(true);
  });
}
