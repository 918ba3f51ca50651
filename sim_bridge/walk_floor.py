"""The simulated Nao's world: a floor that is either a flat plane or a mildly uneven carpet.

The floor may be inclined as a whole (a roll and a pitch about the spawn point); the carpet's
bumps then follow the inclined plane.

The carpet is a PyBullet heightfield of smooth bumps (a few millimetres, wavelength about a
foot length), flattened around the spawn point so the robot starts on level ground. The
floor's friction is set per episode. Visual-only stripes every metre along x make the
distance walked readable in a snapshot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy import ndimage

# The walking area: the robot starts at the origin facing +x.
FIELD_X_M = (-2.0, 18.0)
FIELD_Y_M = (-3.0, 3.0)
CARPET_CELL_M = 0.05
# Radius around the spawn point kept flat, and the distance over which bumps fade in.
FLAT_SPAWN_RADIUS_M = 0.25
FADE_IN_M = 0.5

FLOOR_RGBA = (0.30, 0.55, 0.32, 1.0)
# The carpet's look: a sheet this thick (half) whose top is the floor plane.
FLOOR_LOOK_HALF_THICKNESS_M = 0.001
STRIPE_RGBA = (0.95, 0.95, 0.95, 1.0)


@dataclass(frozen=True)
class Floor:
    """What was built: the floor's body id and its height function (for spawning and tests)."""

    body_id: int
    friction: float
    heights_m: np.ndarray | None  # (rows along x, cols along y) or None for a flat plane
    slope_rp_rad: tuple[float, float] = (0.0, 0.0)  # the floor's roll and pitch about the origin

    @property
    def orientation(self) -> tuple[float, float, float, float]:
        """The floor's rotation (quaternion x, y, z, w) about the spawn point."""
        return floor_orientation(self.slope_rp_rad)

    def plane_height_at(self, x_m: float, y_m: float) -> float:
        """Height of the (inclined) floor plane under (x, y), without the carpet's bumps."""
        if self.slope_rp_rad == (0.0, 0.0):
            return 0.0
        normal = _rotation(self.orientation)[:, 2]
        return float(-(normal[0] * x_m + normal[1] * y_m) / normal[2])

    def height_at(self, x_m: float, y_m: float) -> float:
        """Floor height under (x, y): the inclined plane plus the carpet's bump (nearest cell)."""
        plane = self.plane_height_at(x_m, y_m)
        if self.heights_m is None:
            return plane
        i = int(round((x_m - FIELD_X_M[0]) / CARPET_CELL_M))
        j = int(round((y_m - FIELD_Y_M[0]) / CARPET_CELL_M))
        if 0 <= i < self.heights_m.shape[0] and 0 <= j < self.heights_m.shape[1]:
            return plane + float(self.heights_m[i, j])
        return plane


def floor_orientation(slope_rp_rad: tuple[float, float]) -> tuple[float, float, float, float]:
    """The quaternion of a floor inclined by (roll, pitch) rad."""
    return tuple(p.getQuaternionFromEuler((float(slope_rp_rad[0]), float(slope_rp_rad[1]), 0.0)))


def _rotation(quat) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


def carpet_heights(amplitude_m: float, wavelength_m: float, seed: int) -> np.ndarray:
    """Smooth random bumps with peak |height| = amplitude, flat near the origin."""
    rng = np.random.default_rng(seed)
    nx = int(round((FIELD_X_M[1] - FIELD_X_M[0]) / CARPET_CELL_M)) + 1
    ny = int(round((FIELD_Y_M[1] - FIELD_Y_M[0]) / CARPET_CELL_M)) + 1
    # Random values on a coarse grid (half a wavelength apart), interpolated cubically.
    coarse_step = max(CARPET_CELL_M, wavelength_m / 2.0)
    cx = int(np.ceil((nx - 1) * CARPET_CELL_M / coarse_step)) + 2
    cy = int(np.ceil((ny - 1) * CARPET_CELL_M / coarse_step)) + 2
    coarse = rng.uniform(-1.0, 1.0, (cx, cy))
    fine = ndimage.zoom(coarse, (nx / cx, ny / cy), order=3, mode="nearest")[:nx, :ny]
    fine = fine / max(1e-9, float(np.max(np.abs(fine))))
    xs = FIELD_X_M[0] + CARPET_CELL_M * np.arange(nx)
    ys = FIELD_Y_M[0] + CARPET_CELL_M * np.arange(ny)
    r = np.hypot(xs[:, None], ys[None, :])
    fade = np.clip((r - FLAT_SPAWN_RADIUS_M) / FADE_IN_M, 0.0, 1.0)
    return amplitude_m * fine * fade


def build_floor(client_id: int, *, friction: float, carpet_amplitude_m: float = 0.0,
                carpet_wavelength_m: float = 0.3, carpet_seed: int = 0, stripes: bool = True,
                slope_rp_rad: tuple[float, float] = (0.0, 0.0)) -> Floor:
    """Create the floor in ``client_id``: a plane, or a heightfield carpet if amplitude > 0,
    inclined by ``slope_rp_rad`` (roll, pitch) about the origin."""
    heights = None
    tilt = floor_orientation(slope_rp_rad)
    if carpet_amplitude_m > 0.0:
        heights = carpet_heights(carpet_amplitude_m, carpet_wavelength_m, carpet_seed)
        rows, cols = heights.shape
        # PyBullet's heightfield data is column-major in (x, y) with x varying fastest.
        shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD,
            meshScale=[CARPET_CELL_M, CARPET_CELL_M, 1.0],
            heightfieldData=heights.T.reshape(-1).tolist(),
            numHeightfieldRows=rows,
            numHeightfieldColumns=cols,
            physicsClientId=client_id,
        )
        # Bullet centres a heightfield on its bounding box; shift it back to world heights.
        center = (
            0.5 * (FIELD_X_M[0] + FIELD_X_M[1]),
            0.5 * (FIELD_Y_M[0] + FIELD_Y_M[1]),
            0.5 * (float(heights.min()) + float(heights.max())),
        )
        # Rotated with the floor about the origin (the spawn point stays at height 0).
        position = (_rotation(tilt) @ np.array(center)).tolist()
        # Seen as a flat sheet at the plane's height: left to PyBullet, the carpet's look would be
        # a mesh of its ~97,000 triangles, built for the renderer in every episode (most of the
        # floor's build time) to show bumps of millimetres. Only the look: a visual shape has no
        # part in the physics.
        half_x, half_y = 0.5 * (FIELD_X_M[1] - FIELD_X_M[0]), 0.5 * (FIELD_Y_M[1] - FIELD_Y_M[0])
        look = p.createVisualShape(p.GEOM_BOX, halfExtents=[half_x, half_y, FLOOR_LOOK_HALF_THICKNESS_M],
                                   rgbaColor=FLOOR_RGBA,
                                   visualFramePosition=[0.0, 0.0, -center[2] - FLOOR_LOOK_HALF_THICKNESS_M],
                                   physicsClientId=client_id)
        body = p.createMultiBody(0, shape, look, position, tilt, physicsClientId=client_id)
    else:
        shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client_id)
        body = p.createMultiBody(0, shape, -1, (0.0, 0.0, 0.0), tilt, physicsClientId=client_id)
        p.changeVisualShape(body, -1, rgbaColor=FLOOR_RGBA, physicsClientId=client_id)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client_id)
    if stripes:
        _add_stripes(client_id)
    return Floor(body_id=body, friction=friction, heights_m=heights,
                 slope_rp_rad=(float(slope_rp_rad[0]), float(slope_rp_rad[1])))


def _add_stripes(client_id: int) -> None:
    # Visual only (no collision shape): a white line across the field every metre along x.
    xs = np.arange(int(FIELD_X_M[0]), int(FIELD_X_M[1]) + 1)
    half_y = 0.5 * (FIELD_Y_M[1] - FIELD_Y_M[0])
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.01, half_y, 0.0005], rgbaColor=STRIPE_RGBA,
                                 physicsClientId=client_id)
    p.createMultiBody(0, -1, visual, batchPositions=[[float(x), 0.0, 0.0] for x in xs],
                      physicsClientId=client_id)
