// The server's configuration (GET /api/v1/config): the envelope limits the go-to fields are
// checked against, the rate limits, versions. Reloaded after every (re)connection, since a
// restarted server may run with another geometry file.

import { api } from "./api.js";

export class Config {
  constructor(telemetry) {
    this.raw = null;
    this.limits = null;
    this.maxRateDegS = null;
    this.listeners = [];
    telemetry.on("connected", () => this.load());
  }

  onChange(fn) {
    this.listeners.push(fn);
    if (this.raw) fn(this);
  }

  async load() {
    let raw;
    try {
      raw = await api("/config");
    } catch (err) {
      console.warn("GET /config failed:", err.message);
      return;
    }
    this.raw = raw;
    this.limits = raw.limits ?? null;
    // the attitude rate limit the go-to and jog rates must respect (ConfigPublic.limits)
    const maxRate = raw.limits?.max_rate_deg_s;
    this.maxRateDegS = typeof maxRate === "number" && maxRate > 0 ? maxRate : null;
    for (const fn of this.listeners) fn(this);
  }
}
