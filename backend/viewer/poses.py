"""Poses of every moving node of the 3D view, computed from the kinematics (no viser, no I/O).

The scene is a kinematic tree in the world frame x = east, y = north, z = up (the frame of
:func:`pedestal_core.kinematics.joint_positions`), with the rail plane XOY of paper Fig. 2 at
z = 0. One scene unit is one metre, so every Table IV length appears at true scale
(``mm / MM_PER_UNIT``).

* ``column``: at the origin, turned about z by the azimuth. Its local +y is the bearing the
  dish points to (azimuth = compass bearing, clockwise from north), local +x is 90 deg
  clockwise of that.
* ``platform`` (child of ``column``): at the pitch pivot (0, 0, H0), turned about the column's
  local x by the pitch. Its local +y is the boresight. On it the Hooke hinges are fixed at
  (+-d1, -sqrt(Rp^2 - d^2), d) (P1 at +d1): the column-frame points of
  ``docs/kinematics.md``, P1,2 = (Rp cos(phi - alpha), -+d1, H0 - Rp sin(phi - alpha))
  measured towards the back of the dish, rotated back by the pitch, with alpha = arcsin(d/Rp).
* ``slider_d`` / ``slider_a``: on the rail at bearing theta + 180 deg, local +y radially out.
* ``rod_d`` / ``rod_a``: a segment node whose local z runs from the slider's ball joint
  (local z = -L/2) to the platform's Hooke hinge (local z = +L/2); rod D ends at P2, rod A at P1
  (Eq. 5: both are L long).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedestal_core.geometry import TABLE_IV, Geometry
from pedestal_core.kinematics import joint_positions

MM_PER_UNIT = 1000.0
"""Millimetres per scene unit: the scene is in metres."""

Vector = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class NodePose:
    """Position (scene units, in the parent's frame) and orientation (unit quaternion wxyz)."""

    position: Vector
    wxyz: Vector


@dataclass(frozen=True, slots=True)
class MechanismPoses:
    """Poses of the moving nodes for one attitude (see the module docstring for the frames)."""

    pitch_deg: float
    azimuth_deg: float
    column: NodePose
    platform: NodePose
    slider_d: NodePose
    slider_a: NodePose
    rod_d: NodePose
    rod_a: NodePose
    boresight: Vector
    """Unit boresight in the world frame (Eq. 10's attitude as a direction)."""


def hinges_on_platform_mm(geometry: Geometry = TABLE_IV) -> tuple[Vector, Vector]:
    """Hooke hinges P1 and P2 in the platform's own frame, mm (fixed: they pitch with it)."""
    g = geometry
    back = math.sqrt(g.Rp_mm**2 - g.d_mm**2)  # Rp cos(alpha)
    return np.array([g.d1_mm, -back, g.d_mm]), np.array([-g.d1_mm, -back, g.d_mm])


# The per-frame quaternions are written out for scalars: viser.transforms.SO3 gives the same
# values (the tests compose poses with it) but costs ~50 us per call on one pose, and the view
# computes a dozen per frame at 30 Hz beside the control loop.


def column_rotation(azimuth_rad: float) -> Vector:
    """Yaw of the column (wxyz): turns the north axis (+y) onto the bearing ``azimuth``."""
    half = -0.5 * azimuth_rad
    return np.array([math.cos(half), 0.0, 0.0, math.sin(half)])


def platform_rotation(pitch_rad: float) -> Vector:
    """Pitch of the platform (wxyz) about the column's local x: lifts +y by ``pitch``."""
    half = 0.5 * pitch_rad
    return np.array([math.cos(half), math.sin(half), 0.0, 0.0])


def segment_pose(start_mm: Vector, end_mm: Vector) -> NodePose:
    """Pose of a segment node whose local z axis runs from ``start`` to ``end``.

    The node sits at the midpoint; ``start`` is at local (0, 0, -length/2).
    """
    start = np.asarray(start_mm, dtype=np.float64)
    end = np.asarray(end_mm, dtype=np.float64)
    axis = end - start
    length = float(np.linalg.norm(axis))
    if length == 0.0:
        raise ValueError("segment_pose: start and end coincide; a segment needs a direction")
    ux, uy, uz = (float(c) / length for c in axis)
    # The shortest rotation taking z onto u: q = (1 + z.u, z x u), normalised.
    if uz < -1.0 + 1e-12:
        wxyz = np.array([0.0, 1.0, 0.0, 0.0])  # half a turn about x
    else:
        q = np.array([1.0 + uz, -uy, ux, 0.0])
        wxyz = q / math.sqrt(float(q @ q))
    return NodePose(position=0.5 * (start + end) / MM_PER_UNIT, wxyz=wxyz)


def _slider_pose(point_mm: Vector) -> NodePose:
    bearing = math.atan2(float(point_mm[0]), float(point_mm[1]))
    return NodePose(position=point_mm / MM_PER_UNIT, wxyz=column_rotation(bearing))


def mechanism_poses(
    pitch_deg: float, azimuth_deg: float, geometry: Geometry = TABLE_IV
) -> MechanismPoses:
    """Every moving node's pose for an attitude, from :func:`joint_positions` (Eqs. 5, 10).

    The envelope is not enforced (the view must show an overshoot as it is); a pitch where the
    rods cannot close raises :class:`pedestal_core.kinematics.KinematicsError`.
    """
    pitch_rad = math.radians(pitch_deg)
    azimuth_rad = math.radians(azimuth_deg)
    joints = joint_positions(pitch_rad, azimuth_rad, geometry, check_limits=False)
    return MechanismPoses(
        pitch_deg=float(pitch_deg),
        azimuth_deg=float(azimuth_deg),
        column=NodePose(position=np.zeros(3), wxyz=column_rotation(azimuth_rad)),
        platform=NodePose(
            position=np.array([0.0, 0.0, geometry.H0_mm / MM_PER_UNIT]),
            wxyz=platform_rotation(pitch_rad),
        ),
        slider_d=_slider_pose(joints.slider_d),
        slider_a=_slider_pose(joints.slider_a),
        rod_d=segment_pose(joints.slider_d, joints.hinge_p2),
        rod_a=segment_pose(joints.slider_a, joints.hinge_p1),
        boresight=joints.boresight,
    )
