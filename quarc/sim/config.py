"""Every dimension of the MuJoCo scene, in one place (metres, radians, seconds, kilograms).

The furniture positions are those of :class:`quarc.world.layout.Layout` (holder, dumbwaiter,
door hinge, staging spot); this module adds what a physical scene needs: heights, sizes, the
robot mount, the spoon, the bowls, the balls, the camera. ``docs/WORLD.md`` (section "MuJoCo")
explains which of these were calibrated against the v1 answers and how.

Pure Python: no MuJoCo, no NumPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quarc.world.layout import DEFAULT_LAYOUT, Layout

#: Balls per unit of the task's ``amount``: ``balls = clamp(round(amount / AMOUNT_PER_BALL), 3, 160)``
#: for a positive amount (1600 -> 133 balls, a bowl filled two and a half layers deep; 200 -> 17,
#: a patch in the middle of the floor; 20 -> 3, "only a few").
AMOUNT_PER_BALL = 12
MIN_BALLS = 3
MAX_BALLS = 160


def ball_count(amount: int) -> int:
    """Number of simulated balls standing for ``amount`` (the v1 files' unit) of a topping."""
    if amount <= 0:
        return 0
    return max(MIN_BALLS, min(MAX_BALLS, round(amount / AMOUNT_PER_BALL)))


@dataclass(frozen=True)
class BowlGeometry:
    floor_radius: float = 0.052  # inner radius at the floor
    rim_radius: float = 0.070  # outer radius at the rim (the Layout's bowl radius)
    height: float = 0.062  # rim above the bowl's underside
    wall: float = 0.004  # wall thickness
    base: float = 0.012  # base thickness (floor top above the table): thick enough that a ball pressed into it by the spoon is pushed back up, not through
    segments: int = 16  # wall pieces around the circle
    wall_lift: float = 0.0015  # walls start this far above the base's underside (4 table contacts, not 64)
    mass: float = 0.25
    tofu_height: float = 0.026  # tofu pudding fills the bowl this high above its floor

    @property
    def flare(self) -> float:
        """Outward slope of the wall (radius gained per metre of height)."""
        return (self.rim_radius - self.wall - self.floor_radius) / (self.height - self.base)

    def inner_radius(self, z: float) -> float:
        """Inner radius at height ``z`` above the bowl's underside."""
        return self.floor_radius + self.flare * max(0.0, z - self.base)


@dataclass(frozen=True)
class SpoonGeometry:
    """The spoon, in its own frame: origin where the fingers hold it, +x from the grip towards
    the tray, +z up when the tray is level. A cranked ladle: a short flat grip, a steep neck and
    a tray with walls on three sides, open at the tip."""

    tray_x: float = 0.028  # tray floor centre, forward of the grip (calibrated: sets the scoop's reach)
    tray_z: float = 0.110  # tray floor top, below the grip (the neck clears a bowl's rim)
    tray_length: float = 0.060
    tray_width: float = 0.044
    tray_wall: float = 0.026  # wall height (back and sides)
    thickness: float = 0.003
    grip_length: float = 0.090  # the grip runs backwards from the fingers
    mass: float = 0.06


@dataclass(frozen=True)
class SceneConfig:
    layout: Layout = DEFAULT_LAYOUT
    # table
    table_top: float = 0.45
    table_x: tuple[float, float] = (0.12, 0.94)
    table_y: tuple[float, float] = (-0.55, 0.466)
    table_thickness: float = 0.04
    # robot: link0 of the Panda at (0, 0, mount_z), facing +x, on a pedestal; level with the
    # table top, where a hand pointing down reaches farthest
    mount_z: float = 0.45
    # hand: the Panda's ``end_effector`` site is 5 cm above the fingertips; the spoon's grip
    # sits 4.5 cm below the site, between the finger pads
    grip_depth: float = 0.045
    bowl: BowlGeometry = BowlGeometry()
    spoon: SpoonGeometry = SpoonGeometry()
    ball_radius: float = 0.006
    ball_mass: float = 0.0009
    # tool holder: a pocket, open towards +y, holding the spoon's tray; the spoon slides out
    # along +y (``holder_slide``) before it is lifted
    holder_size: tuple[float, float, float] = (0.072, 0.076, 0.034)  # x, y, z outer
    holder_slide: float = 0.049  # calibrated: sets how far from the holder a bowl is in the way
    # dumbwaiter: a lift shaft beside the table; its opening is at table height, the door on
    # the front face (y = 0.47) is hinged at its +x edge and swings towards the robot
    cabinet_x: tuple[float, float] = (0.33, 0.67)
    cabinet_y: tuple[float, float] = (0.47, 0.77)
    cabinet_height: float = 0.47  # above the table top
    opening_height: float = 0.42
    door_thickness: float = 0.012
    door_height: float = 0.41
    door_open_angle: float = math.pi / 2
    handle_offset: float = 0.035  # handle centre from the door's free edge
    handle_standoff: float = 0.032  # handle axis in front of the door's outer face
    handle_height: float = 0.22  # above the table top
    lift_travel: float = 0.30
    button_xy: tuple[float, float] = (0.305, 0.60)  # call button on a panel left of the shaft
    button_height: float = 0.26
    # camera: the paper's high-angle view from the far side of the table
    camera_pos: tuple[float, float, float] = (1.0, 0.0, 1.5)
    camera_target: tuple[float, float, float] = (0.36, 0.10, 0.42)
    camera_fovy: float = 54.0  # degrees
    width: int = 1920
    height: int = 1080

    @property
    def holder_xy(self) -> tuple[float, float]:
        return self.layout.holder_xy

    @property
    def hinge_xy(self) -> tuple[float, float]:
        return self.layout.door_hinge_xy

    @property
    def door_width(self) -> float:
        return self.layout.door_width

    @property
    def staging_xy(self) -> tuple[float, float]:
        return self.layout.staging_xy

    @property
    def dumbwaiter_xy(self) -> tuple[float, float]:
        return self.layout.dumbwaiter_xy


DEFAULT_CONFIG = SceneConfig()
