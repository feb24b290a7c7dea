// HTTP access to the console's public API (/api/v1), and nothing else.
//
// Every module of the dashboard goes through `api()` so that the token, the JSON handling and
// the reading of the server's error bodies (422 from pydantic, 409 refusals, 401) live in one
// place. See docs/architecture.md, "Errors over HTTP".

export const API_BASE = "/api/v1";

/** The bearer token: `?token=...` in the page address, remembered for this browser tab and
 * then taken out of the address (it travels only in the Authorization header). */
export function authToken() {
  const params = new URLSearchParams(window.location.search);
  const fromUrl = params.get("token");
  if (fromUrl) {
    sessionStorage.setItem("pedestal.token", fromUrl);
    params.delete("token");
    const rest = params.toString();
    window.history.replaceState(null, "", window.location.pathname + (rest ? `?${rest}` : ""));
    return fromUrl;
  }
  return sessionStorage.getItem("pedestal.token");
}

/** An HTTP error from the server, with its status and its messages per field. */
export class ApiError extends Error {
  constructor(status, detail) {
    super(describeDetail(status, detail));
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
    this.fieldErrors = fieldErrors(detail);
  }
}

/** The field a pydantic error location names, dotted ("pitch_deg", "pitch.amplitude_deg"). */
function fieldOf(loc) {
  if (!Array.isArray(loc)) return null;
  const parts = loc.filter((p, i) => !(i === 0 && (p === "body" || p === "query")));
  return parts.length ? parts.join(".") : null;
}

function itemMessage(item) {
  if (typeof item === "string") return item;
  const msg = item.msg ?? JSON.stringify(item);
  const field = fieldOf(item.loc);
  // The service's messages already name the field and the value; pydantic's own may not.
  const leaf = field?.split(".").pop();
  const prefix = field && !msg.includes(leaf) ? `${field}: ` : "";
  const shown = item.input !== undefined && item.input !== null && typeof item.input !== "object"
    && !msg.includes(String(item.input)) ? ` (got ${item.input})` : "";
  return `${prefix}${msg}${shown}`;
}

function describeDetail(status, detail) {
  if (detail === undefined || detail === null) return `HTTP ${status}`;
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) return detail.map(itemMessage).join("; ");
  return JSON.stringify(detail);
}

/** {field: message} from a 422 body; messages without a field go under "_". */
function fieldErrors(detail) {
  const out = {};
  if (!Array.isArray(detail)) return out;
  for (const item of detail) {
    const key = (typeof item === "object" && fieldOf(item.loc)) || "_";
    out[key] = out[key] ? `${out[key]}; ${itemMessage(item)}` : itemMessage(item);
  }
  return out;
}

function authHeaders() {
  const token = authToken();
  return token ? { Authorization: `Bearer ${token}` } : {};
}

/**
 * Call the API. `body` is sent as JSON, `form` (a FormData) as multipart.
 * Resolves to the parsed JSON (or null for an empty body); rejects with ApiError.
 */
export async function api(path, { method = "GET", body, form } = {}) {
  const headers = authHeaders();
  let payload;
  if (form !== undefined) {
    payload = form;
  } else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  const response = await fetch(API_BASE + path, { method, headers, body: payload });
  const text = await response.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = text;
    }
  }
  if (!response.ok) {
    throw new ApiError(response.status, data && typeof data === "object" ? data.detail : data);
  }
  return data;
}

/** A raw authorised GET (for downloads); rejects with ApiError on an HTTP error. */
export async function apiGetRaw(path) {
  const response = await fetch(API_BASE + path, { headers: authHeaders() });
  if (!response.ok) {
    let detail = null;
    try {
      detail = (await response.json()).detail;
    } catch {
      detail = response.statusText;
    }
    throw new ApiError(response.status, detail);
  }
  return response;
}

/** Address of an API resource for a plain link (only usable without a token). */
export function apiUrl(path) {
  return API_BASE + path;
}

/** WebSocket address of the telemetry stream. */
export function wsUrl(rateHz) {
  const scheme = window.location.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${window.location.host}${API_BASE}/ws?rate_hz=${rateHz}`;
}

/** Subprotocols of the telemetry socket: browsers cannot set a header on a WebSocket, so the
 * token rides as `pedestal.bearer.<base64url(token)>`; the server answers `pedestal`. */
export function wsProtocols() {
  const token = authToken();
  if (!token) return ["pedestal"];
  const bytes = new TextEncoder().encode(token);
  const b64 = btoa(String.fromCharCode(...bytes)).replace(/\+/g, "-").replace(/\//g, "_");
  return ["pedestal", `pedestal.bearer.${b64.replace(/=+$/, "")}`];
}
