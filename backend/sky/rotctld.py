"""rotctld server: Hamlib's rotator network protocol on TCP, so that Gpredict, the SatNOGS
client and ``rotctl -m 2`` point the pedestal with no change (protocol in
:mod:`backend.sky.rotctld_protocol`).

* asyncio TCP server (default 127.0.0.1:4533), any number of clients at once; every command
  goes through the :class:`~backend.services.commands.CommandService` (source ``rotctld``),
  the same path as REST.
* At most :data:`~backend.doors.MAX_ROTCTLD_CLIENTS` clients: one more closes the client
  connected last; a client silent for :data:`~backend.doors.ROTCTLD_IDLE_TIMEOUT_S` is closed.
  Pipelined lines are answered :data:`~backend.doors.ROTCTLD_LINES_PER_TURN` at a time, then
  the client's task yields to the event loop (a 200,000-line write cannot hold it).
* Each line gets exactly one reply, written with one ``write`` (Gpredict reads it with one
  recv); an unknown command gets ``RPRT -11``.
* ``P`` answers at once (the move goes on in the loop); an azimuth of 0..360 is mapped onto the
  envelope (270 -> -90); a ``P`` identical to the goal in force changes nothing; positions are
  sky coordinates: the sync offset (:mod:`backend.sky.pointing`) is applied both ways.
* ``M dir speed`` jogs at ``speed`` % of the console's attitude rate limit and keeps the jog's
  dead-man refreshed until ``S``, ``P``, ``K``, ``R`` or the client that started it leaves.
* ``R`` stops a motion (like ``S``); it never clears an estop or a fault (``RPRT -9``):
  that is the operator's act, ``POST /api/v1/reset``.
* ``K`` parks at the configured park pose (mechanical, no offset).

Protocol-level refusals map to Hamlib codes: a value outside a limit -> ``RPRT -21``, a bad
argument -> ``RPRT -1``, a command the mode forbids (estop latched, fault) -> ``RPRT -9``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from dataclasses import dataclass

from backend.doors import MAX_ROTCTLD_CLIENTS, ROTCTLD_IDLE_TIMEOUT_S, ROTCTLD_LINES_PER_TURN
from backend.logs import event
from backend.services.commands import CommandInvalid, CommandRejected, CommandService
from backend.services.snapshot import SnapshotContext, SnapshotPart
from backend.services.state import UnwindPublic
from backend.settings import is_loopback
from backend.sky.pointing import (
    PointingCalibration,
    goto_duration_s,
    unwind_deg,
    wrap_azimuth_deg,
)
from backend.sky.rotctld_protocol import (
    ArgumentError,
    Quit,
    Request,
    RigError,
    RotatorLimits,
    format_angle,
    format_dump_caps,
    format_dump_state,
    format_reply,
    format_status,
    parse_line,
    parse_move,
    parse_number,
)
from pedestal_core.modes import Mode

log = logging.getLogger(__name__)

SOURCE = "rotctld"
MAX_LINE_BYTES = 4096
"""A longer line is not a rotctld command: the client is answered RPRT -8 and dropped."""
JOG_REFRESH_S = 0.2
"""How often an ``M`` keeps the jog alive (below the 0.5 s dead-man of the service)."""
DEFAULT_MOVE_SPEED = 50
MOVING_RATE_DEG_S = 0.05
"""A reference rate above this counts as moving for ``get_status``."""
SMOOTH_AHEAD_MAX_DEG = 10.0
"""Smoothing mode: the reference is never sent further than this beyond the last ``P``'s
direction, per axis (then it holds there until the next command); a refresh that comes late
adds at most what the estimated rate covers in the service's jog dead-man (0.5 s), after
which the jog stops by itself. The clients correct a wrong estimate themselves: they send a
new ``P`` once the position they read is more than their tolerance (4-5 deg) off."""
SMOOTH_PERIOD_S = 0.1
SMOOTH_GAIN_PER_S = 2.0
"""Smoothing mode: how fast the reference is pulled onto the extrapolated direction."""
SMOOTH_MAX_GAP_S = 15.0
"""Two ``P`` further apart than this give no rate (a new target, not the next step)."""
SMOOTH_MAX_STEP_DEG = 20.0
"""Two ``P`` further apart than this (per axis) give no rate either."""
INFO = "Parallel antenna pedestal, 2-DOF (two sliders on a rail)"
"""Under 64 characters: Hamlib's NET rotctl reads get_info into a 64-byte buffer."""


@dataclass(frozen=True, slots=True)
class Unwind:
    """A goto the long way round that a ``P`` forced (the short way leaves the envelope)."""

    from_azimuth_deg: float
    goal: tuple[float, float]
    short_way_deg: float
    rate_deg_s: float
    started_t_s: float
    expected_duration_s: float

    @property
    def turn_deg(self) -> float:
        return self.goal[1] - self.from_azimuth_deg

    def active(self, mode: Mode, goal: tuple[float, float] | None) -> bool:
        """Still running: the loop is on this goto (a new command ends it)."""
        return (mode == Mode.GOTO and goal is not None
                and math.isclose(goal[0], self.goal[0], abs_tol=1e-6)
                and math.isclose(goal[1], self.goal[1], abs_tol=1e-6))

    def public(self, t_s: float) -> UnwindPublic:
        elapsed = max(t_s - self.started_t_s, 0.0)
        return UnwindPublic(
            source=SOURCE, from_azimuth_deg=self.from_azimuth_deg, to_azimuth_deg=self.goal[1],
            turn_deg=self.turn_deg, short_way_deg=self.short_way_deg, rate_deg_s=self.rate_deg_s,
            expected_duration_s=self.expected_duration_s, elapsed_s=elapsed,
            remaining_s=max(self.expected_duration_s - elapsed, 0.0))


@dataclass(frozen=True, slots=True)
class PCommand:
    """A ``P`` as the mechanical pose it asked for, at the loop's time ``t_s``."""

    t_s: float
    pitch_deg: float
    azimuth_deg: float


def smoothed_reference(
    last: PCommand, rate_deg_s: tuple[float, float], t_s: float
) -> tuple[tuple[float, float], tuple[bool, bool]]:
    """Smoothing mode: where the pedestal should point at ``t_s``, the last command moved on
    at the estimated rate, at most SMOOTH_AHEAD_MAX_DEG beyond it per axis; and per axis
    whether that bound holds it (then the rate is not fed forward)."""
    ahead = max(t_s - last.t_s, 0.0)
    out: list[float] = []
    held: list[bool] = []
    for base, rate in ((last.pitch_deg, rate_deg_s[0]), (last.azimuth_deg, rate_deg_s[1])):
        step = rate * ahead
        capped = min(max(step, -SMOOTH_AHEAD_MAX_DEG), SMOOTH_AHEAD_MAX_DEG)
        out.append(base + capped)
        held.append(capped != step)
    return (out[0], out[1]), (held[0], held[1])


def estimated_rate_deg_s(previous: PCommand | None, last: PCommand) -> tuple[float, float]:
    """The target's rate from two successive commands, or none when they are too far apart in
    time or angle to be steps of one track."""
    if previous is None:
        return 0.0, 0.0
    dt = last.t_s - previous.t_s
    dp, da = last.pitch_deg - previous.pitch_deg, last.azimuth_deg - previous.azimuth_deg
    if not (0.05 <= dt <= SMOOTH_MAX_GAP_S) or max(abs(dp), abs(da)) > SMOOTH_MAX_STEP_DEG:
        return 0.0, 0.0
    return dp / dt, da / dt


@dataclass(frozen=True, slots=True)
class RotctldConfig:
    host: str = "127.0.0.1"
    port: int = 4533
    park_pitch_deg: float = 90.0
    park_azimuth_deg: float = 0.0
    smoothing: bool = False
    """Smoothing mode (:class:`PSmoother`): between two ``P`` the pedestal moves on at the
    rate they imply instead of stopping at each."""

    def __post_init__(self) -> None:
        if not is_loopback(self.host):
            raise ValueError(
                f"rotctld_host = {self.host!r}: the rotctld protocol has no authentication, so "
                "it only binds to loopback; reach it from elsewhere through an SSH tunnel"
            )
        if not 0 <= self.port <= 65535:
            raise ValueError(f"rotctld_port = {self.port} is outside [0, 65535]")


class RotctldServer:
    """The TCP server; :meth:`start` binds, :meth:`close` stops it and every client."""

    def __init__(
        self, commands: CommandService, calibration: PointingCalibration,
        config: RotctldConfig | None = None,
    ) -> None:
        self._commands = commands
        self._calibration = calibration
        self.config = config or RotctldConfig()
        self._server: asyncio.base_events.Server | None = None
        self._clients: set[asyncio.Task[None]] = set()
        self._connected_s: dict[asyncio.Task[None], float] = {}
        self.max_clients = MAX_ROTCTLD_CLIENTS
        self.idle_timeout_s = ROTCTLD_IDLE_TIMEOUT_S
        self.evicted = 0
        self._jog_task: asyncio.Task[None] | None = None
        self._jog_owner: object | None = None
        self._move_speed = DEFAULT_MOVE_SPEED
        self._unwind: Unwind | None = None
        self._commands_seen: tuple[PCommand | None, PCommand | None] = (None, None)
        env = commands.envelope
        self._envelope = env
        # Advertise 0..360 as well as the envelope, so that clients with a 0..360 rotator
        # (SatNOGS, rotctl's own range check) send what we then map back (see map_azimuth).
        self.limits = RotatorLimits(
            min_az_deg=min(env.azimuth_min_deg, 0.0),
            max_az_deg=max(env.azimuth_max_deg, 360.0),
            min_el_deg=env.pitch_min_deg,
            max_el_deg=env.pitch_max_deg,
        )

    @property
    def port(self) -> int:
        """The bound port (the configured one, or the one the OS chose for port 0)."""
        if self._server is None or not self._server.sockets:
            return self.config.port
        return int(self._server.sockets[0].getsockname()[1])

    @property
    def client_count(self) -> int:
        return len(self._clients)

    async def start(self) -> None:
        self._server = await asyncio.start_server(
            self._client, self.config.host, self.config.port, limit=MAX_LINE_BYTES
        )
        log.info("rotctld listening on %s:%d", self.config.host, self.port)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        await self._cancel_jog(stop=True)
        for task in list(self._clients):
            task.cancel()
        for task in list(self._clients):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        if self._server is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 2.0)
            self._server = None

    def _admit(self, task: asyncio.Task[None]) -> None:
        """Count ``task`` in; beyond :attr:`max_clients`, the client connected last goes (a
        flood of connections displaces itself; Gpredict's established one stays)."""
        loop = asyncio.get_running_loop()
        if len(self._clients) >= self.max_clients:
            newest = max(self._clients, key=lambda t: self._connected_s.get(t, 0.0))
            self.evicted += 1
            if self.evicted & (self.evicted - 1) == 0:  # 1st, 2nd, 4th, ...: a flood logs little
                log.warning("rotctld: %d clients, the most allowed; closed the one connected "
                            "last (%d so far)", len(self._clients), self.evicted)
            newest.cancel()
            self._clients.discard(newest)
        self._clients.add(task)
        self._connected_s[task] = loop.time()

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._admit(task)
        peer = writer.get_extra_info("peername")
        log.info("rotctld client %s connected", peer)
        answered = 0
        try:
            while True:
                try:
                    async with asyncio.timeout(self.idle_timeout_s):
                        raw = await reader.readuntil(b"\n")
                except TimeoutError:
                    log.info("rotctld client %s silent for %g s: closed", peer,
                             self.idle_timeout_s)
                    break
                except asyncio.IncompleteReadError as exc:
                    raw = exc.partial  # last line without newline, then EOF
                    if not raw.strip():
                        break
                except asyncio.LimitOverrunError:
                    writer.write(b"RPRT -8\n")
                    await writer.drain()
                    break
                request = parse_line(raw.decode("utf-8", errors="replace"))
                if isinstance(request, Quit):
                    break
                if request is not None:
                    reply = await self.handle(request, owner=task)
                    writer.write(reply)
                    await writer.drain()
                if raw and not raw.endswith(b"\n"):
                    break
                answered += 1
                if answered >= ROTCTLD_LINES_PER_TURN:
                    # a pipeline's next lines are already buffered: readuntil would not yield
                    answered = 0
                    await asyncio.sleep(0)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            self._clients.discard(task)
            self._connected_s.pop(task, None)
            if self._jog_owner is task:
                await self._cancel_jog(stop=True)
            writer.close()
            with contextlib.suppress(Exception):
                await writer.wait_closed()
            log.info("rotctld client %s left", peer)

    async def handle(self, request: Request, *, owner: object = None) -> bytes:
        """The reply to one request (bytes of one send)."""
        spec = request.spec
        if spec is None:
            return format_reply(request, RigError.ENAVAIL)
        if not spec.implemented:
            return format_reply(request, RigError.ENIMPL)
        if len(request.args) < len(spec.in_args):
            return format_reply(request, RigError.EINVAL)
        try:
            if spec.name == "dump_state":
                return format_dump_state(request, self.limits)
            if spec.name == "dump_caps":
                return format_dump_caps(request, self.limits, "pedestal")
            values = await getattr(self, f"_do_{spec.name}")(request, owner)
            return format_reply(request, RigError.OK, values)
        except ArgumentError as exc:
            log.info("rotctld %s refused: %s", spec.name, exc)
            return format_reply(request, exc.code)
        except CommandInvalid as exc:
            log.info("rotctld %s refused: %s", spec.name, exc)
            code = RigError.ELIMIT if "outside" in exc.limit else RigError.EINVAL
            return format_reply(request, code)
        except CommandRejected as exc:
            log.info("rotctld %s refused: %s", spec.name, exc.detail)
            return format_reply(request, RigError.ERJCTED)
        except Exception:  # a reply is owed whatever happened; the log keeps the trace
            log.exception("rotctld %s failed", spec.name)
            return format_reply(request, RigError.EINTERNAL)

    # --- commands ------------------------------------------------------------------------

    async def _do_set_pos(self, request: Request, owner: object) -> tuple[str, ...]:
        az = parse_number("Azimuth", request.args[0])
        el = parse_number("Elevation", request.args[1])
        lim = self.limits
        if not lim.min_el_deg <= el <= lim.max_el_deg:
            raise ArgumentError(f"Elevation = {el:g} deg is outside [{lim.min_el_deg:g}, "
                                f"{lim.max_el_deg:g}] deg", RigError.ELIMIT)
        if not lim.min_az_deg <= az <= lim.max_az_deg:
            raise ArgumentError(f"Azimuth = {az:g} deg is outside [{lim.min_az_deg:g}, "
                                f"{lim.max_az_deg:g}] deg", RigError.ELIMIT)
        # sky -> mechanical (sync offset); of the azimuths pointing that way, the short way
        # from where the pedestal is if the envelope allows it (at +180, P -180 stays put),
        # else the in-envelope one nearest (an unwind); a pose the offset pushes out of the
        # envelope is refused by goto (RPRT -21)
        state = self._commands.state()
        pitch, azimuth = self._calibration.to_mechanical(
            el, az, near_azimuth_deg=state.azimuth_deg)
        if self._smoothing_from(pitch, azimuth):
            return ()  # the same P again: the smooth motion from the first one goes on
        await self._cancel_jog(stop=False)
        goal = state.goal
        if (goal is not None and state.mode in (Mode.GOTO, Mode.HOLD)
                and math.isclose(goal.pitch_deg, pitch, abs_tol=1e-6)
                and math.isclose(goal.azimuth_deg, azimuth, abs_tol=1e-6)):
            return ()  # the same P again (Gpredict, SatNOGS repeat theirs): nothing changes
        if unwind_deg(state.azimuth_deg, azimuth) > 1e-6 or self._continues_unwind(
                state.azimuth_deg, azimuth):
            self._commands_seen = (self._commands_seen[1],
                                   PCommand(state.t_s, pitch, azimuth))
            await self._start_unwind(state.t_s, state.pitch_deg, state.azimuth_deg,
                                     (pitch, azimuth))
            return ()
        if self.config.smoothing and state.mode != Mode.TRAJECTORY:
            await self._smooth(PCommand(state.t_s, pitch, azimuth), owner)
            return ()
        await self._commands.goto(pitch, azimuth, source=SOURCE)
        return ()

    async def _smooth(self, command: PCommand, owner: object) -> None:
        """Smoothing mode: move on from ``command`` at the rate estimated from it and the
        previous one, as a rate command (the service's jog, refreshed here) pulled onto
        :func:`smoothed_reference`."""
        previous = self._commands_seen[1]
        self._commands_seen = (previous, command)
        rate = estimated_rate_deg_s(previous, command)
        limit = self._commands.max_rate_deg_s
        await self._commands.jog(*self._smoothing_rates(command, rate, limit),
                                 source=SOURCE)
        self._jog_owner = owner
        self._jog_task = asyncio.create_task(self._keep_smoothing(command, rate, limit))

    def _smoothing_from(self, pitch_deg: float, azimuth_deg: float) -> bool:
        """Smoothing mode runs from a command equal to this one."""
        last = self._commands_seen[1]
        return (self.config.smoothing and self._jog_task is not None
                and not self._jog_task.done() and last is not None
                and math.isclose(last.pitch_deg, pitch_deg, abs_tol=1e-6)
                and math.isclose(last.azimuth_deg, azimuth_deg, abs_tol=1e-6))

    def _smoothing_rates(
        self, command: PCommand, rate: tuple[float, float], limit: float
    ) -> tuple[float, float]:
        state = self._commands.state()
        here = state.target or state
        (pitch, azimuth), held = smoothed_reference(command, rate, state.t_s)
        out = []
        for want, now, r, stop in ((pitch, here.pitch_deg, rate[0], held[0]),
                                   (azimuth, here.azimuth_deg, rate[1], held[1])):
            v = (0.0 if stop else r) + SMOOTH_GAIN_PER_S * (want - now)
            out.append(min(max(v, -limit), limit))
        return out[0], out[1]

    async def _keep_smoothing(
        self, command: PCommand, rate: tuple[float, float], limit: float
    ) -> None:
        commands = self._commands
        try:
            ours = commands.commands_logged  # the jog that started this
            while True:
                await asyncio.sleep(SMOOTH_PERIOD_S)
                mode = commands.state().mode
                if mode == Mode.HOLD and commands.commands_logged == ours:
                    # nobody else acted: the jog's dead-man lapsed because this refresh came
                    # late (the service's event loop was held up); the client's command is
                    # still in force
                    log.warning("rotctld smoothing: the jog's dead-man lapsed between two "
                                "refreshes; smoothing goes on")
                elif mode != Mode.JOG:
                    return  # preempted (REST goto or stop, estop, a fault): stop following
                await commands.jog(*self._smoothing_rates(command, rate, limit), source=SOURCE)
                ours = commands.commands_logged
        except (CommandRejected, CommandInvalid) as exc:
            log.info("rotctld smoothing ended: %s", exc)

    async def _start_unwind(
        self, t_s: float, pitch_deg: float, azimuth_deg: float, goal: tuple[float, float]
    ) -> None:
        """The short way leaves the envelope: turn the long way at the console's rate limit
        (both sliders within their speed limit whatever the pitch), log it, and show it in
        the state (``unwind``) and in ``get_status`` until it ends."""
        rate = self._commands.max_rate_deg_s
        accel = self._commands.limits.accel_deg_s2
        duration = max(goto_duration_s(goal[1] - azimuth_deg, rate, accel),
                       goto_duration_s(goal[0] - pitch_deg, rate, accel))
        previous = self._unwind
        same_way = self._continues_unwind(azimuth_deg, goal[1])
        await self._commands.goto(goal[0], goal[1], rate, source=SOURCE)
        if same_way and previous is not None:  # a client's next step during the unwind
            elapsed = t_s - previous.started_t_s
            self._unwind = Unwind(previous.from_azimuth_deg, goal, previous.short_way_deg, rate,
                                  previous.started_t_s, elapsed + duration)
            return
        short = wrap_azimuth_deg(goal[1] - azimuth_deg)
        self._unwind = Unwind(azimuth_deg, goal, short, rate, t_s, duration)
        log.warning(
            "rotctld: azimuth %.2f -> %.2f leaves the envelope the short way (%+.1f deg); "
            "unwinding %+.1f deg at %.1f deg/s, about %.1f s off target",
            azimuth_deg, goal[1], short, goal[1] - azimuth_deg, rate, duration,
            extra=event("unwind", source=SOURCE, from_azimuth_deg=azimuth_deg,
                        to_azimuth_deg=goal[1], turn_deg=goal[1] - azimuth_deg,
                        short_way_deg=short, rate_deg_s=rate, expected_duration_s=duration))

    def _continues_unwind(self, azimuth_deg: float, to_azimuth_deg: float) -> bool:
        """An unwind runs and this goal lies further on in its direction (the client's next
        step while the pedestal is still on its way round)."""
        unwind, commands = self._unwind, self._commands
        return (unwind is not None and unwind.active(commands.mode, commands.goal)
                and (to_azimuth_deg - azimuth_deg) * unwind.turn_deg > 0.0)

    def snapshot_part(self, context: SnapshotContext) -> SnapshotPart:
        """The forced unwind in progress for the state snapshot (registered by the sky
        component with :meth:`~backend.services.snapshot.SnapshotCache.register`)."""
        unwind = self._unwind
        if unwind is None or not unwind.active(context.mode, context.goal):
            return SnapshotPart()
        return SnapshotPart(unwind=unwind.public(context.t_s))

    async def _do_get_pos(self, request: Request, owner: object) -> tuple[str, ...]:
        state = self._commands.state()
        pitch, azimuth = self._calibration.to_sky(state.pitch_deg, state.azimuth_deg)
        return format_angle(azimuth), format_angle(pitch)

    async def _do_stop(self, request: Request, owner: object) -> tuple[str, ...]:
        await self._cancel_jog(stop=False)
        await self._commands.stop(source=SOURCE)
        return ()

    async def _do_park(self, request: Request, owner: object) -> tuple[str, ...]:
        await self._cancel_jog(stop=False)
        await self._commands.goto(self.config.park_pitch_deg, self.config.park_azimuth_deg,
                                  source=SOURCE)
        return ()

    async def _do_reset(self, request: Request, owner: object) -> tuple[str, ...]:
        try:
            int(request.args[0])
        except ValueError as exc:
            raise ArgumentError(f"Reset = {request.args[0]!r} is not an integer") from exc
        await self._cancel_jog(stop=False)
        mode = self._commands.mode
        if mode in (Mode.ESTOP, Mode.FAULT):
            raise CommandRejected(
                f"R refused: clearing an {mode} is the operator's act (POST /api/v1/reset)"
            )
        await self._commands.stop(source=SOURCE)
        return ()

    async def _do_move(self, request: Request, owner: object) -> tuple[str, ...]:
        (pitch_sign, az_sign), speed = parse_move(request.args[0], request.args[1])
        if speed != -1:
            self._move_speed = speed
        rate = self._commands.max_rate_deg_s * self._move_speed / 100.0
        pitch_rate, az_rate = pitch_sign * rate, az_sign * rate
        await self._commands.jog(pitch_rate, az_rate, source=SOURCE)
        await self._cancel_jog(stop=False)
        self._jog_owner = owner
        self._jog_task = asyncio.create_task(self._keep_jogging(pitch_rate, az_rate))
        return ()

    async def _do_get_info(self, request: Request, owner: object) -> tuple[str, ...]:
        return (INFO,)

    async def _do_get_status(self, request: Request, owner: object) -> tuple[str, ...]:
        state = self._commands.state()
        flags: set[str] = set()
        if state.mode in (Mode.JOG, Mode.GOTO, Mode.TRAJECTORY):
            # attitude rates from the measured slider speeds (Eq. 14: azimuth rate is their
            # mean, pitch rate has the sign of their difference since dtheta/dphi > 0)
            s1, s2 = state.motors.speed1_deg_s, state.motors.speed2_deg_s
            az_rate, pitch_rate = 0.5 * (s1 + s2), 0.5 * (s1 - s2)
            flags.add("MOVING")
            if abs(az_rate) > MOVING_RATE_DEG_S:
                flags.update(("MOVING_AZ", "MOVING_RIGHT" if az_rate > 0 else "MOVING_LEFT"))
            if abs(pitch_rate) > MOVING_RATE_DEG_S:
                flags.update(("MOVING_EL", "MOVING_UP" if pitch_rate > 0 else "MOVING_DOWN"))
        if state.unwind is not None:
            # the long way round: its direction from the first instant, whatever the ramp-up
            flags -= {"MOVING_LEFT", "MOVING_RIGHT"}
            flags.update(("MOVING", "MOVING_AZ",
                          "MOVING_RIGHT" if state.unwind.turn_deg > 0 else "MOVING_LEFT"))
        env = self._envelope
        if state.pitch_deg >= env.pitch_max_deg - 0.01:
            flags.add("LIMIT_UP")
        if state.pitch_deg <= env.pitch_min_deg + 0.01:
            flags.add("LIMIT_DOWN")
        if state.azimuth_deg <= env.azimuth_min_deg + 0.01:
            flags.add("LIMIT_LEFT")
        if state.azimuth_deg >= env.azimuth_max_deg - 0.01:
            flags.add("LIMIT_RIGHT")
        return (format_status(flags),)

    # --- jog dead-man --------------------------------------------------------------------

    async def _keep_jogging(self, pitch_rate: float, az_rate: float) -> None:
        try:
            while True:
                await asyncio.sleep(JOG_REFRESH_S)
                if self._commands.state().mode != Mode.JOG:
                    return  # preempted (REST goto, estop, a limit): stop refreshing
                await self._commands.jog(pitch_rate, az_rate, source=SOURCE)
        except (CommandRejected, CommandInvalid) as exc:
            log.info("rotctld move ended: %s", exc)

    async def _cancel_jog(self, *, stop: bool) -> None:
        task, self._jog_task, self._jog_owner = self._jog_task, None, None
        if task is None:
            return
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        if stop and self._commands.state().mode == Mode.JOG:
            await self._commands.stop(source=SOURCE)
