"""The 3D scene of the pedestal in viser: built once from the geometry, then driven by poses.

Tree (names as in viser; frames in :mod:`backend.viewer.poses`):

* ``/ground``, ``/base/plate``, ``/base/rail``, ``/base/zero_mark``, ``/compass/{N,E,S,W}``:
  static. The compass labels sit at their bearings (N = +y, E = +x), so the azimuth the
  dashboard shows is the bearing the dish points to.
* ``/actual/...`` the mechanism at the measured attitude and ``/ghost/...`` the same parts,
  translucent, at the target attitude (hidden without a target): ``column`` (turns in
  azimuth) with ``column/platform`` (pitches) carrying the dish, the Hooke hinges P1/P2 and
  the boresight ray; ``slider_d``/``slider_a`` on the rail; ``rod_d``/``rod_a`` from each
  slider's ball joint to its hinge.
* ``/trail``: the fading trail of the boresight.

Afterwards only poses, visibility and the trail's segments change, all inside one
``server.atomic()`` block per frame so that sliders, rods and platform move together.

viser skips a pose assignment that is within ``numpy.allclose`` (rtol 1e-5) of the node's
current pose; at this scale that is below 2 um, far under a pixel.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import viser
from viser.transforms import SO3

from backend.viewer.meshes import paraboloid_dish, torus
from backend.viewer.poses import (
    MM_PER_UNIT,
    MechanismPoses,
    hinges_on_platform_mm,
    mechanism_poses,
    segment_pose,
)
from backend.viewer.trail import BoresightTrail
from pedestal_core.geometry import TABLE_IV, Geometry

Rgb = tuple[int, int, int]


@dataclass(frozen=True, slots=True)
class ViewStyle:
    """Sizes of the parts the paper does not dimension (mm), and colours.

    Table IV fixes R, Rp, d, H0, L and d1; everything here is a drawing choice, sized like
    the prototype of paper Fig. 19 (a dish about as wide as the rail, parts a few mm thick).
    """

    dish_diameter_mm: float = 160.0
    dish_focal_ratio: float = 0.4
    """f/D of a prime-focus reflector."""
    dish_offset_mm: float = 15.0
    """Dish vertex in front of the pitch axis."""
    rail_tube_mm: float = 4.0
    base_margin_mm: float = 30.0
    base_thickness_mm: float = 8.0
    rod_radius_mm: float = 3.0
    column_radius_mm: float = 9.0
    joint_radius_mm: float = 5.5
    boresight_length_mm: float = 300.0
    trail_radius_mm: float = 260.0
    compass_radius_mm: float = 205.0
    ghost_opacity: float = 0.28
    trail_points: int = 180
    trail_step_deg: float = 1.0
    """A new trail tip once the boresight turned this far: 5 trail updates/s at 5 deg/s."""
    metal: Rgb = (150, 155, 165)
    base: Rgb = (205, 205, 210)
    column: Rgb = (95, 100, 110)
    platform: Rgb = (185, 190, 200)
    dish: Rgb = (240, 240, 245)
    slider_d: Rgb = (210, 60, 60)
    """Slider D (theta1) and its rod."""
    slider_a: Rgb = (50, 110, 210)
    """Slider A (theta2) and its rod."""
    boresight: Rgb = (235, 120, 20)
    ghost: Rgb = (60, 170, 255)


def _mm(value: float) -> float:
    return value / MM_PER_UNIT


def _vec_mm(*xyz: float) -> np.ndarray:
    return np.asarray(xyz, dtype=np.float64) / MM_PER_UNIT


def _yield_gil() -> None:
    """Let a waiting thread run now (``sleep(0)`` releases the GIL).

    The view is refreshed from a thread of its own, but shares the GIL with the control loop:
    a waiting thread only forces the GIL free after the switch interval (5 ms), so one long
    pure-Python stretch here could delay a tick by that much. A viser pose assignment costs
    tens of microseconds; yielding between nodes keeps every stretch that short.
    """
    time.sleep(0)


_LABEL_LIFT = _vec_mm(0.0, 0.0, 14.0)
"""Slider labels float this far above the ball joint."""

_ALONG_X = SO3.from_y_radians(math.pi / 2.0).wxyz
"""Turns a node's local z axis (a cylinder's axis) onto x."""


@dataclass(slots=True)
class MechanismNodes:
    """Handles of one copy of the moving mechanism (the actual one or the ghost)."""

    root: viser.FrameHandle
    column: viser.FrameHandle
    platform: viser.FrameHandle
    slider_d: viser.BoxHandle
    slider_a: viser.BoxHandle
    rod_d: viser.CylinderHandle
    rod_a: viser.CylinderHandle
    hinge_p1: viser.IcosphereHandle
    hinge_p2: viser.IcosphereHandle
    ball_d: viser.IcosphereHandle
    ball_a: viser.IcosphereHandle
    boresight: viser.LineSegmentsHandle
    dish: viser.MeshHandle

    def set_poses(self, poses: MechanismPoses) -> None:
        """Assign the poses that move (column and platform only turn: their origins are fixed
        and were placed by :meth:`place_fixed`)."""
        self.column.wxyz = poses.column.wxyz
        self.platform.wxyz = poses.platform.wxyz
        for handle, pose in (
            (self.slider_d, poses.slider_d),
            (self.slider_a, poses.slider_a),
            (self.rod_d, poses.rod_d),
            (self.rod_a, poses.rod_a),
        ):
            _yield_gil()
            handle.position = pose.position
            handle.wxyz = pose.wxyz

    def place_fixed(self, poses: MechanismPoses) -> None:
        self.column.position = poses.column.position
        self.platform.position = poses.platform.position


def _add_mechanism(
    scene: viser.SceneApi,
    root: str,
    geometry: Geometry,
    style: ViewStyle,
    *,
    ghost: bool,
) -> MechanismNodes:
    """Add one copy of the moving parts under ``root`` (the ghost is translucent, one colour)."""
    g, s = geometry, style
    opacity = s.ghost_opacity if ghost else None

    def color(rgb: Rgb) -> Rgb:
        return s.ghost if ghost else rgb

    def segment(name: str, start_mm: np.ndarray, end_mm: np.ndarray, radius_mm: float, rgb: Rgb):
        pose = segment_pose(start_mm, end_mm)
        return scene.add_cylinder(
            name,
            radius=_mm(radius_mm),
            height=float(np.linalg.norm(end_mm - start_mm)) / MM_PER_UNIT,
            color=color(rgb),
            opacity=opacity,
            position=pose.position,
            wxyz=pose.wxyz,
            cast_shadow=not ghost,
        )

    root_handle = scene.add_frame(root, show_axes=False)
    column = scene.add_frame(f"{root}/column", show_axes=False)
    bottom = -(s.rail_tube_mm * 3.0)
    segment(
        f"{root}/column/shaft",
        np.array([0.0, 0.0, bottom]),
        np.array([0.0, 0.0, g.H0_mm]),
        s.column_radius_mm,
        s.column,
    )
    scene.add_cylinder(
        f"{root}/column/axle",
        radius=_mm(4.0),
        height=_mm(2.0 * s.column_radius_mm + 40.0),
        color=color(s.metal),
        opacity=opacity,
        position=_vec_mm(0.0, 0.0, g.H0_mm),
        wxyz=_ALONG_X,
    )
    platform = scene.add_frame(f"{root}/column/platform", show_axes=False)
    p1, p2 = hinges_on_platform_mm(g)
    bar_centre = 0.5 * (p1 + p2)
    scene.add_box(
        f"{root}/column/platform/crossbar",
        color=color(s.platform),
        dimensions=(_mm(2.0 * g.d1_mm), _mm(8.0), _mm(8.0)),
        opacity=opacity,
        position=bar_centre / MM_PER_UNIT,
    )
    segment(f"{root}/column/platform/lever", np.zeros(3), bar_centre, 5.0, s.platform)
    dish_vertex = np.array([0.0, s.dish_offset_mm, 0.0])
    segment(f"{root}/column/platform/mount", np.zeros(3), dish_vertex, 6.0, s.platform)
    focal_mm = s.dish_focal_ratio * s.dish_diameter_mm
    vertices, faces = paraboloid_dish(_mm(s.dish_diameter_mm), _mm(focal_mm))
    dish = scene.add_mesh_simple(
        f"{root}/column/platform/dish",
        vertices,
        faces,
        color=color(s.dish),
        opacity=opacity,
        side="double",
        position=dish_vertex / MM_PER_UNIT,
    )
    feed = dish_vertex + np.array([0.0, focal_mm, 0.0])
    scene.add_icosphere(
        f"{root}/column/platform/feed",
        radius=_mm(6.0),
        color=color(s.metal),
        opacity=opacity,
        position=feed / MM_PER_UNIT,
    )
    rim_y = s.dish_offset_mm + s.dish_diameter_mm**2 / (16.0 * focal_mm)
    rim_r = 0.5 * s.dish_diameter_mm
    struts = np.array(
        [
            [[rim_r * math.cos(a), rim_y, rim_r * math.sin(a)], feed]
            for a in (math.pi / 2.0, math.pi / 2.0 + 2.0944, math.pi / 2.0 + 4.1888)
        ]
    )
    scene.add_line_segments(
        f"{root}/column/platform/struts",
        struts / MM_PER_UNIT,
        colors=color(s.metal),
        thickness=_mm(1.5),
    )
    boresight = scene.add_line_segments(
        f"{root}/column/platform/boresight",
        np.array([[dish_vertex, [0.0, s.boresight_length_mm, 0.0]]]) / MM_PER_UNIT,
        colors=color(s.boresight),
        thickness=_mm(2.5),
    )
    hinge_p1 = scene.add_icosphere(
        f"{root}/column/platform/hinge_p1",
        radius=_mm(s.joint_radius_mm),
        color=color(s.slider_a),
        opacity=opacity,
        position=p1 / MM_PER_UNIT,
    )
    hinge_p2 = scene.add_icosphere(
        f"{root}/column/platform/hinge_p2",
        radius=_mm(s.joint_radius_mm),
        color=color(s.slider_d),
        opacity=opacity,
        position=p2 / MM_PER_UNIT,
    )

    def slider(name: str, rgb: Rgb) -> tuple[viser.BoxHandle, viser.IcosphereHandle]:
        body = scene.add_box(
            f"{root}/{name}",
            color=color(rgb),
            dimensions=(_mm(28.0), _mm(18.0), _mm(10.0)),
            opacity=opacity,
        )
        # The ball joint's centre is the slider node's origin (the rail plane, z = 0); the
        # body hangs below it around the rail.
        ball = scene.add_icosphere(
            f"{root}/{name}/ball",
            radius=_mm(s.joint_radius_mm),
            color=color(s.metal),
            opacity=opacity,
            position=_vec_mm(0.0, 0.0, 0.0),
        )
        return body, ball

    slider_d, ball_d = slider("slider_d", s.slider_d)
    slider_a, ball_a = slider("slider_a", s.slider_a)
    zero = np.zeros(3)
    up = np.array([0.0, 0.0, g.L_mm])
    rod_d = segment(f"{root}/rod_d", zero, up, s.rod_radius_mm, s.slider_d)
    rod_a = segment(f"{root}/rod_a", zero, up, s.rod_radius_mm, s.slider_a)
    return MechanismNodes(
        root=root_handle,
        column=column,
        platform=platform,
        slider_d=slider_d,
        slider_a=slider_a,
        rod_d=rod_d,
        rod_a=rod_a,
        hinge_p1=hinge_p1,
        hinge_p2=hinge_p2,
        ball_d=ball_d,
        ball_a=ball_a,
        boresight=boresight,
        dish=dish,
    )


def _add_static(
    scene: viser.SceneApi, geometry: Geometry, style: ViewStyle
) -> dict[str, viser.LabelHandle]:
    """Ground, base, rail and compass; returns the compass labels by letter."""
    g, s = geometry, style
    plate_top = -3.0 * s.rail_tube_mm
    ground = plate_top - s.base_thickness_mm
    scene.add_grid(
        "/ground",
        width=_mm(2.4 * s.compass_radius_mm),
        height=_mm(2.4 * s.compass_radius_mm),
        plane="xy",
        cell_size=_mm(25.0),
        section_size=_mm(100.0),
        position=_vec_mm(0.0, 0.0, ground - 0.5),
    )
    scene.add_cylinder(
        "/base/plate",
        radius=_mm(g.R_mm + s.base_margin_mm),
        height=_mm(s.base_thickness_mm),
        color=s.base,
        radial_segments=96,
        position=_vec_mm(0.0, 0.0, plate_top - 0.5 * s.base_thickness_mm),
    )
    vertices, faces = torus(_mm(g.R_mm), _mm(s.rail_tube_mm))
    scene.add_mesh_simple(
        "/base/rail",
        vertices,
        faces,
        color=s.metal,
        side="double",
        position=_vec_mm(0.0, 0.0, -2.0 * s.rail_tube_mm),
    )
    # The rail's zero mark faces south (bearing 180 deg): a slider at rail angle a sits at
    # bearing a + 180 deg (pedestal_core.geometry).
    scene.add_box(
        "/base/zero_mark",
        color=(30, 30, 30),
        dimensions=(_mm(3.0), _mm(16.0), _mm(1.0)),
        position=_vec_mm(0.0, -(g.R_mm + 0.5 * s.base_margin_mm), plate_top + 0.5),
    )
    ticks = []
    for bearing_deg in range(0, 360, 15):
        b = math.radians(bearing_deg)
        inner = g.R_mm + s.base_margin_mm + 6.0
        outer = inner + (14.0 if bearing_deg % 90 == 0 else 7.0)
        direction = np.array([math.sin(b), math.cos(b), 0.0])
        ticks.append([direction * inner, direction * outer])
    ticks_mm = np.asarray(ticks) + np.array([0.0, 0.0, ground])
    scene.add_line_segments(
        "/compass/ticks", ticks_mm / MM_PER_UNIT, colors=(90, 90, 90), thickness=_mm(1.5)
    )
    labels = {}
    for text, label_bearing_deg in (("N", 0.0), ("E", 90.0), ("S", 180.0), ("W", 270.0)):
        b = math.radians(label_bearing_deg)
        labels[text] = scene.add_label(
            f"/compass/{text}",
            text,
            position=_vec_mm(
                s.compass_radius_mm * math.sin(b), s.compass_radius_mm * math.cos(b), ground
            ),
            font_screen_scale=1.6,
            anchor="center-center",
        )
    return labels


@dataclass(slots=True)
class SceneState:
    """What the scene shows now (kept for readers and tests; poses live in the handles)."""

    pitch_deg: float | None = None
    azimuth_deg: float | None = None
    target: tuple[float, float] | None = None
    frames: int = 0


@dataclass
class MechanismScene:
    """Builds the scene on a viser server once; :meth:`show` moves it to a new state."""

    server: viser.ViserServer
    geometry: Geometry = TABLE_IV
    style: ViewStyle = field(default_factory=ViewStyle)

    def __post_init__(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        with self.server.atomic():
            self.compass = _add_static(scene, self.geometry, self.style)
            self.actual = _add_mechanism(scene, "/actual", self.geometry, self.style, ghost=False)
            self.ghost = _add_mechanism(scene, "/ghost", self.geometry, self.style, ghost=True)
            self.ghost.root.visible = False
            # Top-level labels placed each frame: viser 1.1.1's browser client leaves a label
            # where it first drew it when only its parent moves (seen in the screenshot test).
            self.slider_labels = (
                scene.add_label("/labels/slider_d", "D (theta1)", anchor="bottom-center"),
                scene.add_label("/labels/slider_a", "A (theta2)", anchor="bottom-center"),
            )
            rest = mechanism_poses(0.0, 0.0, self.geometry)
            for nodes in (self.actual, self.ghost):
                nodes.place_fixed(rest)
                nodes.set_poses(rest)
            self.trail = BoresightTrail(
                center=_vec_mm(0.0, 0.0, self.geometry.H0_mm),
                radius=_mm(self.style.trail_radius_mm),
                max_points=self.style.trail_points,
                min_step_deg=self.style.trail_step_deg,
                color=self.style.boresight,
            )
            points, colors = self.trail.segments()
            self.trail_handle = scene.add_line_segments(
                "/trail", points, colors=colors, thickness=_mm(2.0)
            )
        self.state = SceneState()
        camera = self.server.initial_camera
        camera.position = (0.25, -0.33, 0.23)
        camera.look_at = (0.0, 0.0, 0.09)
        camera.up = (0.0, 0.0, 1.0)

    def show(
        self, pitch_deg: float, azimuth_deg: float, target: tuple[float, float] | None
    ) -> bool:
        """Move the mechanism to an attitude and the ghost to ``target`` in one atomic frame.

        The ghost is hidden without a target and while the attitude is within
        :data:`GHOST_HIDDEN_WITHIN_DEG` of it. Returns False (and sends nothing) when neither
        the attitude nor the target changed since the last call. Raises
        :class:`pedestal_core.kinematics.KinematicsError` (the scene unchanged) when a pitch
        cannot be closed by the rods.
        """
        if target is not None and _coincide(target, (pitch_deg, azimuth_deg)):
            target = None  # on target: a ghost inside the real parts would only veil them
        attitude = (float(pitch_deg), float(azimuth_deg))
        target = None if target is None else (float(target[0]), float(target[1]))
        state = self.state
        moved = attitude != (state.pitch_deg, state.azimuth_deg)
        retargeted = target != state.target or state.frames == 0
        if not (moved or retargeted):
            return False
        actual = mechanism_poses(*attitude, self.geometry) if moved else None
        ghost = mechanism_poses(*target, self.geometry) if retargeted and target else None
        with self.server.atomic():
            if actual is not None:
                self.actual.set_poses(actual)
                for label, slider in zip(
                    self.slider_labels, (actual.slider_d, actual.slider_a), strict=True
                ):
                    label.position = slider.position + _LABEL_LIFT
                _yield_gil()
                if self.trail.add(actual.boresight):
                    points, colors = self.trail.segments()
                    self.trail_handle.points = points
                    self.trail_handle.colors = colors
            if ghost is not None:
                self.ghost.set_poses(ghost)
            self.ghost.root.visible = target is not None
        state.pitch_deg, state.azimuth_deg = attitude
        state.target = target
        state.frames += 1
        return True


GHOST_HIDDEN_WITHIN_DEG = 0.2
"""The ghost is hidden while the attitude is this close to the target on both axes."""


def _coincide(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return (
        abs(a[0] - b[0]) <= GHOST_HIDDEN_WITHIN_DEG
        and abs(math.remainder(a[1] - b[1], 360.0)) <= GHOST_HIDDEN_WITHIN_DEG
    )
