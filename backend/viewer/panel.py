"""The viser GUI panel beside the 3D view: ESTOP, the live numbers and a go-to.

The ESTOP, go-to and stop buttons call the same :class:`~backend.services.commands.CommandService`
coroutines as the REST routes (``source="viser"``), scheduled onto the service's event loop
with ``asyncio.run_coroutine_threadsafe``: viser runs button callbacks on its own thread pool,
and the command service must only be entered from the loop it lives on. There is no other
path from this panel to the motors. Refusals (409) and bad values (422) are shown in the
panel with the service's own message.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Coroutine
from typing import Any

import viser

from backend.services.commands import CommandInvalid, CommandRejected, CommandService
from backend.services.state import StatePublic
from pedestal_core.geometry import Geometry

log = logging.getLogger(__name__)

COMMAND_TIMEOUT_S = 5.0
"""How long a button waits for the command service to accept or refuse a command."""


def state_markdown(state: StatePublic) -> str:
    """The panel's numbers as a small markdown table (degrees, as on the dashboard)."""
    target, goal = state.target, state.goal
    rows = [
        ("mode", state.mode),
        ("pitch", f"{state.pitch_deg:.2f} deg"),
        ("azimuth", f"{state.azimuth_deg:.2f} deg"),
        ("theta1 (D)", f"{state.theta1_deg:.2f} deg"),
        ("theta2 (A)", f"{state.theta2_deg:.2f} deg"),
        (
            "target",
            "none" if target is None else f"{target.pitch_deg:.2f} / {target.azimuth_deg:.2f} deg",
        ),
        (
            "goal",
            "none" if goal is None else f"{goal.pitch_deg:.2f} / {goal.azimuth_deg:.2f} deg",
        ),
    ]
    if state.error is not None:
        rows.append(("error", f"{state.error.pitch_deg:+.3f} / {state.error.azimuth_deg:+.3f} deg"))
    if state.faults:
        rows.append(("faults", "; ".join(state.faults)))
    body = "\n".join(f"| {name} | {value} |" for name, value in rows)
    return "| | |\n|---|---|\n" + body


class ViewerPanel:
    """Numbers and go-to in viser's control panel; commands go to ``commands`` only."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        commands: CommandService,
        geometry: Geometry,
        service_loop: asyncio.AbstractEventLoop,
        allow_commands: bool,
    ) -> None:
        self._commands = commands
        self._service_loop = service_loop
        env = geometry.envelope
        gui = server.gui
        # First and alone at the top: an operator whose focus is in the 3D view stops from here.
        self.estop_button = gui.add_button(
            "ESTOP", color="red", icon=viser.Icon.HAND_STOP, disabled=not allow_commands
        )
        self._envelope = env
        start = self._field_values(commands.state()) or (45.0, 0.0)
        with gui.add_folder("Go to"):
            self.pitch, self.azimuth = (
                gui.add_number(
                    f"{axis} (deg)",
                    initial,
                    min=low,
                    max=high,
                    step=0.1,
                    disabled=not allow_commands,
                )
                for axis, initial, low, high in (
                    ("pitch", start[0], env.pitch_min_deg, env.pitch_max_deg),
                    ("azimuth", start[1], env.azimuth_min_deg, env.azimuth_max_deg),
                )
            )
            self.goto_button = gui.add_button("Go to", disabled=not allow_commands)
            self.stop_button = gui.add_button("Stop", color="orange", disabled=not allow_commands)
            self.status = gui.add_markdown(
                ""
                if allow_commands
                else "Commands are off: viser has no login and this view is served beyond "
                "loopback. Command from the dashboard (it sends the token)."
            )
        # Below the go-to, so that the numbers re-flowing as they change never move a button.
        with gui.add_folder("Pedestal"):
            self.numbers = gui.add_markdown("waiting for the control loop")
        self._last_numbers = ""
        if allow_commands:
            self.estop_button.on_click(_on_click(self.estop))
            self.goto_button.on_click(_on_click(self.goto))
            self.stop_button.on_click(_on_click(self.stop))
        server.on_client_connect(lambda _client: self.start_from_pose(commands.state()))

    def start_from_pose(self, state: StatePublic) -> None:
        """Put the go-to fields at the current pose (rounded to their 0.1 deg step), so that
        pressing Go to without typing does not move the dish; done when a browser connects."""
        pose = self._field_values(state)
        if pose is not None:
            # viser's stubs show value as read-only; its handles set it (and the browser's field)
            self.pitch.value, self.azimuth.value = pose  # type: ignore[misc]

    def _field_values(self, state: StatePublic) -> tuple[float, float] | None:
        """The pose rounded to the fields' 0.1 deg step and kept within their limits (a jog
        can end a hair past the edge); None before the control loop's first tick."""
        env = self._envelope
        pose = (state.pitch_deg, state.azimuth_deg)
        if not all(math.isfinite(v) for v in pose):
            return None
        return (
            min(max(round(pose[0], 1), env.pitch_min_deg), env.pitch_max_deg),
            min(max(round(pose[1], 1), env.azimuth_min_deg), env.azimuth_max_deg),
        )

    def show(self, state: StatePublic) -> None:
        """Refresh the numbers (sends only when the rounded text changed)."""
        text = state_markdown(state)
        if text != self._last_numbers:
            self.numbers.content = text
            self._last_numbers = text

    def goto(self) -> str:
        """Send the panel's pitch and azimuth to ``CommandService.goto``; returns the status."""
        pitch, azimuth = float(self.pitch.value), float(self.azimuth.value)
        return self._send(
            self._commands.goto(pitch, azimuth, source="viser"),
            f"goto {pitch:.2f} / {azimuth:.2f} deg accepted",
        )

    def estop(self) -> str:
        """``CommandService.estop``: motors cut on the next tick, latched until reset."""
        return self._send(
            self._commands.estop(source="viser"),
            "ESTOP accepted: motors off, latched; reset from the dashboard",
        )

    def stop(self) -> str:
        return self._send(self._commands.stop(source="viser"), "stop accepted")

    def _send(self, command: Coroutine[Any, Any, object], accepted: str) -> str:
        future = asyncio.run_coroutine_threadsafe(command, self._service_loop)
        try:
            future.result(timeout=COMMAND_TIMEOUT_S)
            status = accepted
        except CommandRejected as exc:
            status = f"refused (409): {exc.detail}"
        except CommandInvalid as exc:
            status = f"invalid (422): {exc.msg}"
        except TimeoutError:
            future.cancel()
            status = f"no answer from the command service within {COMMAND_TIMEOUT_S:g} s"
        log.info("viser panel: %s", status)
        self.status.content = status
        return status


def _on_click(action: Callable[[], object]) -> Callable[[object], None]:
    """A button handler that runs ``action`` and drops its result (a handler returns None)."""

    def handler(_event: object) -> None:
        action()

    return handler
