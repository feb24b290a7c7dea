"""The fading trail of where the boresight has pointed (pure, no viser).

The trail keeps the last ``max_points`` tips of the boresight on a sphere of ``radius`` around
the pitch pivot. A new tip is kept only once the boresight has turned ``min_step_deg`` from the
last kept one, so a dish at rest adds nothing and the segments (hence the messages sent to the
browsers) change only while it moves. Colours fade from ``color`` (newest) to ``background``
(oldest) by age rank.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray


class BoresightTrail:
    """Ring buffer of boresight tips and its line segments with fading colours."""

    def __init__(
        self,
        *,
        center: NDArray[np.float64],
        radius: float,
        max_points: int = 240,
        min_step_deg: float = 0.25,
        color: tuple[int, int, int] = (230, 90, 20),
        background: tuple[int, int, int] = (255, 255, 255),
    ) -> None:
        if max_points < 2:
            raise ValueError(f"trail max_points = {max_points} must be >= 2")
        if not radius > 0.0:
            raise ValueError(f"trail radius = {radius} must be > 0")
        self.center = np.asarray(center, dtype=np.float64)
        self.radius = float(radius)
        self.max_points = int(max_points)
        self._cos_step = math.cos(math.radians(min_step_deg))
        self._color = np.asarray(color, dtype=np.float64)
        self._background = np.asarray(background, dtype=np.float64)
        self._directions: deque[NDArray[np.float64]] = deque(maxlen=self.max_points)

    def __len__(self) -> int:
        return len(self._directions)

    def add(self, boresight: NDArray[np.float64]) -> bool:
        """Offer a unit boresight vector; True when it was kept (the segments changed)."""
        u = np.asarray(boresight, dtype=np.float64)
        u = u / np.linalg.norm(u)
        if self._directions and float(np.dot(self._directions[-1], u)) > self._cos_step:
            return False
        self._directions.append(u)
        return True

    def clear(self) -> None:
        self._directions.clear()

    def tips(self) -> NDArray[np.float64]:
        """Kept tips, oldest first, shape (n, 3)."""
        if not self._directions:
            return np.zeros((0, 3))
        return self.center + self.radius * np.asarray(self._directions)

    def segments(self) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
        """(points (n-1, 2, 3), colours (n-1, 2, 3)) joining consecutive tips, oldest first.

        With fewer than two tips a single zero-length segment at the centre is returned, so
        that the scene node always has valid arrays.
        """
        tips = self.tips()
        if len(tips) < 2:
            points = np.repeat(self.center[None, None, :], 2, axis=1)
            colors = np.broadcast_to(self._background, (1, 2, 3))
            return points.astype(np.float32), colors.astype(np.uint8)
        points = np.stack([tips[:-1], tips[1:]], axis=1)
        # Age rank 0 (oldest) .. 1 (newest), measured against the full buffer length so that
        # a short young trail is already vivid.
        rank = np.arange(len(tips), dtype=np.float64) + (self.max_points - len(tips))
        weight = (rank / (self.max_points - 1))[:, None]
        colors = self._background + weight * (self._color - self._background)
        seg_colors = np.stack([colors[:-1], colors[1:]], axis=1)
        return points.astype(np.float32), np.round(seg_colors).astype(np.uint8)
