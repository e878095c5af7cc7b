"""Pedestrians: the Helbing & Molnár (1995) social force model, vectorized over all humans with numpy."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Helbing & Molnár 1995, table values: relaxation time, the interaction potential V0·exp(-b/σ), the wall
# potential U0·exp(-d/R), the anisotropy of perception (2φ = 200°, weight c outside the field of view),
# and Δt, the "step" of the other pedestrian that stretches its potential into an ellipse along its motion.
TAU = 0.5
V0 = 2.1
SIGMA = 0.3
U0 = 10.0
R_WALL = 0.2
COS_PHI = math.cos(math.radians(100.0))
C_BEHIND = 0.5
STEP_TIME = 2.0
# Humans may walk a little faster than they like when pushed, never much more (as in pedsim).
MAX_SPEED_FACTOR = 1.3
# How far ahead on its lane a human aims: short enough that lateral offsets are corrected within metres.
LANE_LOOKAHEAD = 2.0


def desired_velocity(pos: FloatArray, direction: FloatArray, lane: FloatArray, speed: FloatArray) -> FloatArray:
    """Each human's preferred velocity: its own speed toward a point on its lane a little way ahead."""
    aim = np.empty_like(pos)
    aim[:, 0] = direction * LANE_LOOKAHEAD
    aim[:, 1] = lane - pos[:, 1]
    norm = np.sqrt(np.einsum("ij,ij->i", aim, aim))
    return aim * (speed / np.maximum(norm, 1e-9))[:, None]


def acceleration(
    pos: FloatArray,
    vel: FloatArray,
    desired: FloatArray,
    radius: float,
    agent_pos: FloatArray,
    agent_vel: FloatArray,
    agent_radius: FloatArray,
    half_width: float,
    door_x: float | None,
) -> FloatArray:
    """The social force per unit mass on each of n humans (m/s²).

    `agent_*` lists every agent a human reacts to: the n humans themselves first (row i is human i, so the
    diagonal is skipped), then any others (the robot). Walls are the lines y = ±half_width and, while it
    is closed, the door line x = door_x.
    """
    n = pos.shape[0]
    accel = (desired - vel) / TAU

    d = pos[:, None, :] - agent_pos[None, :, :]  # from each agent to each human, (n, m, 2)
    step = agent_vel[None, :, :] * STEP_TIME
    dmy = d - step
    dn = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    dmyn = np.sqrt(np.einsum("ijk,ijk->ij", dmy, dmy))
    yn2 = np.einsum("ijk,ijk->ij", step, step)
    s = dn + dmyn
    b = 0.5 * np.sqrt(np.maximum(s * s - yn2, 1e-12))
    # The 1995 model treats pedestrians as points; measuring b from the bodies' surfaces keeps the force
    # scale right for discs of finite size. Overlaps are left to the physics, so the exponent is capped.
    surface = np.maximum(b - (radius + agent_radius)[None, :], -0.05)
    magnitude = (V0 / SIGMA) * np.exp(-surface / SIGMA)
    safe_dn = np.maximum(dn, 1e-9)
    safe_dmyn = np.maximum(dmyn, 1e-9)
    grad = (s / (4.0 * np.maximum(b, 1e-9)))[:, :, None] * (
        d / safe_dn[:, :, None] + dmy / safe_dmyn[:, :, None]
    )
    force = magnitude[:, :, None] * grad
    diag = np.arange(n)
    force[diag, diag, :] = 0.0

    # Anisotropy: what is behind a pedestrian (outside ±100° of its desired direction) counts half.
    speed = np.sqrt(np.einsum("ij,ij->i", desired, desired))
    e = desired / np.maximum(speed, 1e-9)[:, None]
    toward = -np.einsum("ijk,ik->ij", force, e)
    fnorm = np.sqrt(np.einsum("ijk,ijk->ij", force, force))
    weight = np.where(toward >= fnorm * COS_PHI, 1.0, C_BEHIND)
    accel += np.einsum("ijk,ij->ik", force, weight)

    # Walls, as in the 1995 paper: the distance of the pedestrian's centre to the nearest wall point.
    up = half_width - pos[:, 1]
    down = pos[:, 1] + half_width
    accel[:, 1] += (U0 / R_WALL) * (np.exp(-np.maximum(down, 0.0) / R_WALL) - np.exp(-np.maximum(up, 0.0) / R_WALL))
    if door_x is not None:
        dx = pos[:, 0] - door_x
        accel[:, 0] += np.sign(dx) * (U0 / R_WALL) * np.exp(-np.abs(dx) / R_WALL)
    return accel


def cap_speed(vel: FloatArray, preferred: FloatArray) -> FloatArray:
    """Velocities clipped to MAX_SPEED_FACTOR times each human's preferred speed."""
    limit = preferred * MAX_SPEED_FACTOR
    speed = np.sqrt(np.einsum("ij,ij->i", vel, vel))
    scale = np.minimum(1.0, limit / np.maximum(speed, 1e-9))
    return vel * scale[:, None]


def turn_around(
    x: FloatArray,
    direction: FloatArray,
    lane: FloatArray,
    x_min: float,
    x_max: float,
    door_x: float | None,
    door_margin: float,
) -> None:
    """Humans at the end of the hallway (or at a closed door) turn back, keeping to their own right side.

    Mutates `direction` and `lane` in place. Mirroring the lane keeps right-hand traffic (a human on its
    right going one way is on its right going back), which is what lets lanes form in a crowded hallway.
    """
    back = ((direction > 0) & (x >= x_max)) | ((direction < 0) & (x <= x_min))
    if door_x is not None:
        ahead = direction * (door_x - x)
        back |= (ahead > 0) & (ahead < door_margin)
    if np.any(back):
        direction[back] = -direction[back]
        lane[back] = -lane[back]
