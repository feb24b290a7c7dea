// The activity log: what happened, newest first, with the time of day (as OctoPrint's terminal,
// an INDI client's message log or a SatNOGS station's log give their operators). After an
// estop or a fault the operator can read back the sequence: the modes the pedestal went
// through, faults appearing and clearing, the link dropping and coming back, trajectory phases
// (approach, running, done), and every message a panel of this page showed (a go-to accepted,
// arrived or refused, a check result, a reset). It lives in this tab only; "Save" writes it to
// a text file.

import { $ } from "./dom.js";

const MAX_ENTRIES = 300;
/** The message lines whose every new text is logged, by the panel they belong to. */
const WATCHED = {
  "goto-msg": "go to", "jog-msg": "jog", "traj-check-result": "trajectory",
  "ctl-msg": "controller", "sessions-msg": "sessions", "passes-msg": "passes", notice: "status",
};

const HTML = `
  <h2>Activity <span class="hint">this tab, newest first</span>
    <span class="tools">
      <button id="activity-save" class="btn small" type="button">Save</button>
      <button id="activity-clear" class="btn small" type="button">Clear</button>
    </span>
  </h2>
  <ol id="activity-list" class="activity" aria-live="off"></ol>`;

function clock(date = new Date()) {
  return date.toTimeString().slice(0, 8);
}

export function initActivity(telemetry) {
  const card = document.createElement("section");
  card.className = "card wide";
  card.id = "activity";
  card.setAttribute("aria-label", "Activity log");
  card.innerHTML = HTML;
  ($("view3d").parentElement ?? document.body).insertBefore(card, $("view3d"));
  const list = $("activity-list");
  const entries = [];

  function log(kind, text) {
    const entry = { t: clock(), kind, text };
    entries.unshift(entry);
    if (entries.length > MAX_ENTRIES) entries.pop();
    const li = document.createElement("li");
    li.dataset.kind = kind;
    const time = document.createElement("time");
    time.textContent = entry.t;
    const what = document.createElement("span");
    what.className = "activity-kind";
    what.textContent = kind;
    li.append(time, what, document.createTextNode(text));
    list.prepend(li);
    while (list.children.length > MAX_ENTRIES) list.lastElementChild.remove();
  }

  let last = null;
  telemetry.on("state", (s) => {
    if (!last || s.mode !== last.mode) log("mode", last ? `${last.mode} → ${s.mode}` : `mode ${s.mode}`);
    const before = new Set(last?.faults ?? []);
    const now = new Set(s.faults ?? []);
    for (const f of now) if (!before.has(f)) log("fault", f);
    for (const f of before) if (!now.has(f)) log("fault", `cleared: ${f}`);
    const phase = s.trajectory ? `${s.trajectory.name} ${s.trajectory.phase}` : null;
    const lastPhase = last?.trajectory ? `${last.trajectory.name} ${last.trajectory.phase}` : null;
    if (phase && phase !== lastPhase) log("trajectory", phase);
    last = s;
  });
  telemetry.on("link", ({ connected, reason }) => {
    if (!connected && last) log("link", `lost${reason ? `: ${reason}` : ""}`);
    if (!connected) last = null;
  });
  telemetry.on("connected", () => log("link", "connected"));

  for (const [id, panel] of Object.entries(WATCHED)) {
    const el = document.getElementById(id);
    if (!el) continue;
    // One entry per time a panel sets its message (a repeat of the same words included: a
    // second refusal is news); the panels set a message only when there is something to say.
    new MutationObserver(() => {
      const text = el.textContent.trim();
      if (text && !el.hidden) log(panel, text.replace(/\s*\n\s*/g, " "));
    }).observe(el, { childList: true, characterData: true, subtree: true });
  }

  $("activity-clear").addEventListener("click", () => {
    entries.length = 0;
    list.replaceChildren();
  });
  $("activity-save").addEventListener("click", () => {
    const text = entries.slice().reverse().map((e) => `${e.t}\t${e.kind}\t${e.text}`).join("\n");
    const a = document.createElement("a");
    a.href = URL.createObjectURL(new Blob([`${text}\n`], { type: "text/plain" }));
    a.download = `pedestal-activity-${new Date().toISOString().slice(0, 19).replaceAll(":", "-")}.txt`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  });
}
