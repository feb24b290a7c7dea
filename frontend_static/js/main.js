// The dashboard's entry point: one telemetry link and one configuration shared by every panel.
// A panel is a module with an init function taking what it needs; to add one (the 3D view of
// Step 9, say), write frontend_static/js/<panel>.js and call its init here.

import { Config } from "./config.js";
import { initCharts } from "./charts.js";
import { initController } from "./controller.js";
import { initGoto } from "./goto.js";
import { initJog } from "./jog.js";
import { initPasses } from "./passes.js";
import { initSessions } from "./sessions.js";
import { initStatus } from "./status.js";
import { Telemetry } from "./telemetry.js";
import { initTrajectory } from "./trajectory.js";
import { initView3d } from "./view3d.js";

const telemetry = new Telemetry({ rateHz: 50 });
const config = new Config(telemetry);

initStatus(telemetry);
initCharts(telemetry);
initJog(telemetry, config);
initGoto(telemetry, config);
initTrajectory(telemetry);
initController(telemetry);
initSessions(telemetry);
initPasses(telemetry);
initView3d(config);

// Exposed for a curious operator's devtools console; nothing depends on it.
window.pedestal = { telemetry, config };

telemetry.start();
