// Recorded sessions (GET /api/v1/sessions, newest first): summaries, a download per format
// (GET /sessions/{id}/download?format=csv|json, a plain link the browser streams to disk, or a
// fetched blob when a token is needed), and delete. The list reloads after every reconnection
// and whenever a recording starts or ends.
//
// A run that an estop or a fault ended is listed as such ("estopped", "fault"), not as
// "completed"; the end reason is under it. Delete asks again in the row itself (a second
// press within a few seconds), never with a modal confirm(), which blocked the page (the
// ESTOP button and Esc included) while it was open.

import { api, apiGetRaw, apiUrl, authToken } from "./api.js";
import { $, fmt, fmtDuration, refusal, showMessage } from "./dom.js";

const FORMATS = ["csv", "json"];
const CONFIRM_MS = 6000;

/** What the list says of a session: an estop or a fault that ended it, else its state. */
export function outcome(session) {
  const ended = /\bmode (estop|fault)\b/.exec(session.end_reason ?? "")?.[1];
  if (session.state === "completed" && ended) return ended === "estop" ? "estopped" : "fault";
  return session.state ?? "—";
}

function stateCell(session) {
  const td = document.createElement("td");
  const label = outcome(session);
  const main = document.createElement("span");
  main.textContent = `${label}${session.kind ? ` (${session.kind})` : ""}`;
  if (label === "estopped" || label === "fault" || label === "interrupted") main.className = "bad-text";
  td.append(main);
  if (session.end_reason) {
    const reason = document.createElement("div");
    reason.className = "end-reason";
    reason.textContent = session.end_reason;
    td.append(reason);
  }
  return td;
}

function cell(content) {
  const td = document.createElement("td");
  if (content instanceof Node) td.append(content);
  else td.textContent = content;
  return td;
}

/** "pitch / azimuth" of one summary entry per axis (summary.scores.<pose>.<axis>.<key>).
 * pose "measured": the encoder-derived pose (the paper's score; summary.axes in sessions
 * recorded before the scores had names); "true": the pose behind the tooth gap, which only
 * a simulated board knows (absent from a real board's session: "—"). */
function perAxis(summary, key, digits, pose = "measured") {
  const axes = summary?.scores?.[pose] ?? (pose === "measured" ? summary?.axes : undefined);
  if (!axes) return "—";
  const show = (v) => (Array.isArray(v) ? `[${v.map((x) => fmt(x, digits)).join(", ")}]` : fmt(v, digits));
  return `${show(axes.pitch?.[key])} / ${show(axes.azimuth?.[key])}`;
}

async function downloadWithToken(path, link) {
  const response = await apiGetRaw(path);
  const disposition = response.headers.get("Content-Disposition") ?? "";
  const name = /filename="?([^";]+)"?/.exec(disposition)?.[1] ?? link.download;
  const url = URL.createObjectURL(await response.blob());
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

export function initSessions(telemetry) {
  const body = $("sessions-body");
  let recordingId = undefined;
  // Sessions whose Delete was pressed once, with the timer that disarms it: kept here, not in
  // the row, because the list is re-rendered whenever it reloads (a recording that ends, an
  // estop's refresh), and the second press must find "Confirm delete" where the first left it.
  const armed = new Map();

  function showDelete(button, id) {
    const asking = armed.has(id);
    button.textContent = asking ? "Confirm delete" : "Delete";
    button.classList.toggle("danger", asking);
  }

  function row(session) {
    const tr = document.createElement("tr");
    tr.dataset.sessionId = String(session.id);
    const summary = session.summary ?? {};
    const links = document.createElement("span");
    for (const format of FORMATS) {
      const path = `/sessions/${session.id}/download?format=${format}`;
      const a = document.createElement("a");
      a.className = "btn small";
      a.textContent = format.toUpperCase();
      a.href = apiUrl(path);
      a.download = `session-${session.id}.${format}`;
      a.dataset.format = format;
      if (authToken()) {
        a.addEventListener("click", (event) => {
          event.preventDefault();
          downloadWithToken(path, a).catch((err) => showMessage("sessions-msg", err.message, "bad"));
        });
      }
      links.append(a);
    }
    const del = document.createElement("button");
    del.type = "button";
    del.className = "btn small";
    del.dataset.deleteId = String(session.id);
    showDelete(del, session.id);
    del.addEventListener("click", () => {
      if (!armed.has(session.id)) {
        armed.set(session.id, setTimeout(() => {
          armed.delete(session.id);
          // the row may have been re-rendered since: the button that is in the list now
          const now = body.querySelector(`button[data-delete-id="${session.id}"]`);
          if (now) showDelete(now, session.id);
        }, CONFIRM_MS));
        showDelete(del, session.id);
        return;
      }
      clearTimeout(armed.get(session.id));
      armed.delete(session.id);
      remove(session);
    });
    tr.append(
      cell(String(session.id)),
      cell(session.name ?? ""),
      cell(session.start_utc ? new Date(session.start_utc).toLocaleString() : "—"),
      cell(session.state === "recording" ? "recording…" : fmtDuration(summary.duration_s)),
      stateCell(session),
      cell(perAxis(session.summary, "itae", 3)),
      cell(perAxis(session.summary, "itae", 3, "true")),
      cell(perAxis(session.summary, "error_band_deg", 2)),
      cell(links),
      cell(del),
    );
    return tr;
  }

  let recheck = null;
  let rechecks = 0;
  async function load() {
    clearTimeout(recheck);
    try {
      const page = await api("/sessions");
      const sessions = page.items ?? [];
      body.replaceChildren(...(sessions.length ? sessions.map(row) : [emptyRow()]));
      showMessage("sessions-msg", page.total > sessions.length ? `newest ${sessions.length} of ${page.total}` : "");
      // The live state says a recording ended but the list still says "recording": the
      // recorder is closing it; look again shortly (a few times at most).
      const stale = sessions.some((x) => x.state === "recording" && x.id !== recordingId);
      rechecks = stale ? rechecks + 1 : 0;
      if (stale && rechecks <= 10) recheck = setTimeout(load, 500);
    } catch (err) {
      showMessage("sessions-msg", refusal(err, "the sessions list could not be read"), "bad");
    }
  }

  async function remove(session) {
    let result;
    try {
      await api(`/sessions/${session.id}`, { method: "DELETE" });
      result = [`deleted session ${session.id}`, "ok"];
    } catch (err) {
      result = [refusal(err, "delete refused"), "bad"];
    }
    await load();
    showMessage("sessions-msg", ...result);
  }

  const recordButton = $("record-btn");
  recordButton.addEventListener("click", async () => {
    try {
      if (recordingId) {
        const id = recordingId;
        await api(`/sessions/${id}/stop`, { method: "POST" });
        await load();
        showMessage("sessions-msg", `stopped recording session ${id}`, "ok");
      } else {
        const name = $("record-name").value.trim() || `manual ${new Date().toISOString().slice(0, 19)}`;
        const created = await api("/sessions", { method: "POST", body: { name } });
        showMessage("sessions-msg", `recording session ${created?.id ?? ""}`, "ok");
      }
    } catch (err) {
      showMessage("sessions-msg", refusal(err, "recording refused"), "bad");
    }
  });

  $("sessions-refresh").addEventListener("click", load);
  telemetry.on("connected", load);
  telemetry.on("state", (s) => {
    const id = s.recording?.session_id ?? null;
    if (recordingId !== undefined && id !== recordingId) load();
    recordingId = id;
    const label = id ? `Stop recording #${id}` : "Record";
    if (recordButton.textContent !== label) recordButton.textContent = label;
    recordButton.setAttribute("aria-pressed", String(Boolean(id)));
  });
}

function emptyRow() {
  const tr = document.createElement("tr");
  const td = cell("no recorded sessions");
  td.colSpan = 10;
  tr.append(td);
  return tr;
}
