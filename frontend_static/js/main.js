// The dashboard's entry point: one telemetry link and one configuration shared by every panel.
// A panel is a module with an init function taking what it needs; to add one (a new card,
// say), write frontend_static/js/<panel>.js and call its init here.

import { initActivity } from "./activity.js";
import { Config } from "./config.js";
import { initCharts } from "./charts.js";
import { initController } from "./controller.js";
import { initGoto } from "./goto.js";
import { initJog } from "./jog.js";
import { initPasses } from "./passes.js";
import { initSessions } from "./sessions.js";
import { initSky } from "./sky.js";
import { initStatus } from "./status.js";
import { Telemetry } from "./telemetry.js";
import { initTrajectory } from "./trajectory.js";
import { initUnwind } from "./unwind.js";
import { initView3d } from "./view3d.js";

const telemetry = new Telemetry({ rateHz: 50 });
const config = new Config(telemetry);

initStatus(telemetry);
initSky(telemetry);
const charts = initCharts(telemetry);
initJog(telemetry, config);
initGoto(telemetry, config);
initTrajectory(telemetry, config);
initController(telemetry);
initSessions(telemetry);
initPasses(telemetry);
initView3d(config, telemetry);
initActivity(telemetry);
initUnwind(telemetry);
keepScrolledContentBelowTheStickyBar();

// Exposed for a curious operator's devtools console (and the browser tests' look at the
// charts' scales); nothing in the page depends on it.
window.pedestal = { telemetry, config, charts };

/** Whatever is scrolled into view (a focused field, a link to a card) lands below the part of
 *  the page that stays on screen: the status bar and readouts, or on a phone the bar alone. */
function keepScrolledContentBelowTheStickyBar() {
  const top = document.getElementById("top");
  const bar = document.getElementById("statusbar");
  const update = () => {
    const sticky = getComputedStyle(top).display === "contents" ? bar : top;
    document.documentElement.style.scrollPaddingTop = `${sticky.offsetHeight + 8}px`;
  };
  const observer = new ResizeObserver(update);
  observer.observe(top);
  observer.observe(bar);
  window.addEventListener("resize", update);
  update();
}

telemetry.start();
