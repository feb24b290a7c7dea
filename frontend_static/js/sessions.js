// Recorded sessions (GET /api/v1/sessions, newest first): summaries, a download per format
// (GET /sessions/{id}/download?format=csv|json, a plain link the browser streams to disk, or a
// fetched blob when a token is needed), and delete. The list reloads after every reconnection
// and whenever a recording starts or ends.

import { api, apiGetRaw, apiUrl, authToken } from "./api.js";
import { $, fmt, fmtDuration, showMessage } from "./dom.js";

const FORMATS = ["csv", "json"];

function cell(content) {
  const td = document.createElement("td");
  if (content instanceof Node) td.append(content);
  else td.textContent = content;
  return td;
}

/** "pitch / azimuth" of one summary entry per axis (summary.axes.<axis>.<key>). */
function perAxis(summary, key, digits) {
  const axes = summary?.axes;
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
    del.textContent = "Delete";
    del.addEventListener("click", () => remove(session));
    tr.append(
      cell(String(session.id)),
      cell(session.name ?? ""),
      cell(session.start_utc ? new Date(session.start_utc).toLocaleString() : "—"),
      cell(session.state === "recording" ? "recording…" : fmtDuration(summary.duration_s)),
      cell(`${session.state ?? "—"}${session.kind ? ` (${session.kind})` : ""}`),
      cell(perAxis(session.summary, "itae", 3)),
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
      showMessage("sessions-msg", `GET /sessions failed: ${err.message}`, "bad");
    }
  }

  async function remove(session) {
    if (!window.confirm(`Delete session ${session.id}${session.name ? ` (${session.name})` : ""}?`)) return;
    let outcome;
    try {
      await api(`/sessions/${session.id}`, { method: "DELETE" });
      outcome = [`deleted session ${session.id}`, "ok"];
    } catch (err) {
      outcome = [`delete refused (${err.status ?? "network"}): ${err.message}`, "bad"];
    }
    await load();
    showMessage("sessions-msg", ...outcome);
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
      showMessage("sessions-msg", `recording refused (${err.status ?? "network"}): ${err.message}`, "bad");
    }
  });

  $("sessions-refresh").addEventListener("click", load);
  telemetry.on("connected", load);
  telemetry.on("state", (s) => {
    const id = s.recording?.session_id ?? null;
    if (recordingId !== undefined && id !== recordingId) load();
    recordingId = id;
    recordButton.textContent = id ? `Stop recording #${id}` : "Record";
    recordButton.setAttribute("aria-pressed", String(Boolean(id)));
  });
}

function emptyRow() {
  const tr = document.createElement("tr");
  const td = cell("no recorded sessions");
  td.colSpan = 9;
  tr.append(td);
  return tr;
}
