// The telemetry link: one WebSocket to /api/v1/ws that brings state frames (50 Hz by default)
// and carries the low-latency commands (jog, stop, estop).
//
// It reconnects by itself after a drop or a server restart (backoff 0.25 s doubling to 2 s)
// and, once connected again, fetches GET /api/v1/state so the page shows the true state at
// once rather than the last frame seen before the drop. A socket that stays open but brings no
// frame for WATCHDOG_MS is treated as lost; time the page itself did not run (its main thread
// held, e.g. by software WebGL's first draws) does not count: the frames that came meanwhile
// are still queued, and closing the socket then would end an operator's hold. Listeners:
//   on("state", snapshot)       every state frame (and the fresh GET /state after a reconnect)
//   on("view", snapshot)        the newest of them at most every VIEW_MS, for the readouts:
//                               nobody reads digits that change 50 times a second, and
//                               redrawing them each frame kept a core of the browser busy
//   on("link", {connected, attempt, reason})   connection changes
//   on("connected")             after every (re)connection: reload config, controller, ...
//   on("reply", message)        ack / error replies to commands sent over the socket

import { api, wsProtocols, wsUrl } from "./api.js";

const WATCHDOG_MS = 2000;
const WATCHDOG_CHECK_MS = 500;
export const VIEW_MS = 100;
const BACKOFF_MIN_MS = 250;
const BACKOFF_MAX_MS = 2000;

export class Telemetry {
  constructor({ rateHz = 50 } = {}) {
    this.rateHz = rateHz;
    this.socket = null;
    this.connected = false;
    this.attempt = 0;
    this.lastFrameAt = 0;
    this.lastT = -Infinity;
    this.listeners = new Map();
    this.retryTimer = null;
    this.pendingView = null;
    this.viewTimer = null;
    this.viewAt = -Infinity;
    this.lastCheckAt = performance.now();
    this.watchdog = setInterval(() => this.checkWatchdog(), WATCHDOG_CHECK_MS);
  }

  on(event, fn) {
    if (!this.listeners.has(event)) this.listeners.set(event, []);
    this.listeners.get(event).push(fn);
  }

  emit(event, payload) {
    for (const fn of this.listeners.get(event) ?? []) {
      try {
        fn(payload);
      } catch (err) {
        console.error(`telemetry listener for ${event} failed`, err);
      }
    }
  }

  start() {
    this.open();
  }

  open() {
    this.retryTimer = null;
    this.attempt += 1;
    let socket;
    try {
      socket = new WebSocket(wsUrl(this.rateHz), wsProtocols());
    } catch (err) {
      this.scheduleRetry(String(err));
      return;
    }
    this.socket = socket;
    socket.addEventListener("open", () => this.onOpen(socket));
    socket.addEventListener("message", (event) => this.onMessage(socket, event));
    socket.addEventListener("close", (event) => this.onClose(socket, event));
    // An error is always followed by a close event; the close handler does the work.
    socket.addEventListener("error", () => {});
  }

  async onOpen(socket) {
    if (socket !== this.socket) return;
    this.connected = true;
    this.lastFrameAt = performance.now();
    this.lastT = -Infinity;
    this.attempt = 0;
    this.emit("link", { connected: true, attempt: 0, reason: "" });
    this.emit("connected");
    try {
      const snapshot = await api("/state");
      // A frame that came over the socket meanwhile is newer; keep it.
      if (socket === this.socket && this.connected && !(snapshot.t_s < this.lastT)) {
        this.lastT = snapshot.t_s;
        this.emitState(snapshot);
      }
    } catch (err) {
      console.warn("GET /state after connecting failed:", err.message);
    }
  }

  onMessage(socket, event) {
    if (socket !== this.socket) return;
    let message;
    try {
      message = JSON.parse(event.data);
    } catch {
      console.warn("telemetry: a frame that is not JSON was ignored");
      return;
    }
    if (message.type === "state") {
      this.lastFrameAt = performance.now();
      this.lastT = message.t_s;
      this.emitState(message);
    } else {
      this.emit("reply", message);
    }
  }

  /** "state" now, "view" now or at the end of the current VIEW_MS (the newest by then). */
  emitState(snapshot) {
    this.emit("state", snapshot);
    this.pendingView = snapshot;
    const wait = this.viewAt + VIEW_MS - performance.now();
    if (wait <= 0) this.flushView();
    else if (this.viewTimer === null) this.viewTimer = setTimeout(() => this.flushView(), wait);
  }

  flushView() {
    clearTimeout(this.viewTimer);
    this.viewTimer = null;
    const snapshot = this.pendingView;
    if (snapshot === null) return;
    this.pendingView = null;
    this.viewAt = performance.now();
    this.emit("view", snapshot);
  }

  onClose(socket, event) {
    if (socket !== this.socket) return;
    const wasConnected = this.connected;
    this.connected = false;
    // a frame from before the drop must not refill the readouts the link's loss blanks
    clearTimeout(this.viewTimer);
    this.viewTimer = null;
    this.pendingView = null;
    this.socket = null;
    if (wasConnected) console.warn(`telemetry: connection closed (code ${event.code}); reconnecting`);
    this.explainClose(event.code).then((reason) => this.scheduleRetry(reason));
  }

  /** Why the socket closed, in words: a refused token is worth telling the operator. */
  async explainClose(code) {
    try {
      await api("/health");
    } catch (err) {
      if (err.status === 401) {
        return "the server wants a token: open this page as /?token=TOKEN";
      }
      if (err.status === undefined) return "the server does not answer";
    }
    return `connection closed (code ${code})`;
  }

  scheduleRetry(reason) {
    if (this.retryTimer !== null) return;
    const delay = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * 2 ** Math.max(0, this.attempt - 1));
    this.emit("link", { connected: false, attempt: this.attempt, reason, retryInMs: delay });
    this.retryTimer = setTimeout(() => this.open(), delay);
  }

  checkWatchdog() {
    const now = performance.now();
    const pageStalled = now - this.lastCheckAt > 2 * WATCHDOG_CHECK_MS;
    this.lastCheckAt = now;
    if (!this.connected || !this.socket) return;
    if (pageStalled) {
      // Judge the link on time the page ran: the frames queued behind this check come first.
      this.lastFrameAt = Math.max(this.lastFrameAt, now - WATCHDOG_CHECK_MS);
      return;
    }
    if (now - this.lastFrameAt > WATCHDOG_MS) {
      console.warn(`telemetry: no state frame for ${WATCHDOG_MS} ms, reconnecting`);
      this.socket.close();
    }
  }

  /** Send a command over the socket; returns false when there is no open connection. */
  send(message) {
    if (!this.connected || !this.socket || this.socket.readyState !== WebSocket.OPEN) {
      return false;
    }
    this.socket.send(JSON.stringify(message));
    return true;
  }
}
