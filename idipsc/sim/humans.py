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
STEP_TIME = 0.5
# Share of the repulsion from what is straight ahead that turns into a step to the right.
SIDESTEP = 0.4
# Humans may walk a little faster than they like when pushed, never much more (as in pedsim).
MAX_SPEED_FACTOR = 1.3
# How far ahead on its lane a human aims: short enough that lateral offsets are corrected within metres.
LANE_LOOKAHEAD = 2.0
# A blocked pedestrian steps aside this much harder (at a standstill; in proportion to its blockage).
FRUSTRATION = 2.0
# A blocked pedestrian aims to pass whatever stands in its way within DETOUR_RANGE ahead, this far from
# its (social) surface, on a side that leaves this much room to the wall.
DETOUR_RANGE = 3.0
DETOUR_CLEARANCE = 0.2
DETOUR_WALL_ROOM = 0.3

# Why blockage matters: a pure social force has standstills. A 1 m/s walker meeting a robot that waits in
# or beside its lane is pushed back by the robot exactly as hard as its goal pulls it on, and its lane (or
# a wall) holds it against the sidestep; the robot in turn waits for the walker. In the door trials that
# froze both for 15–40 s, and it made most of the demonstrators' own timeouts. A person who cannot walk on
# picks a side of what blocks them and goes round it decidedly; here, in proportion to how far short of its
# preferred speed a walker makes, its lane moves to the nearer side that has room (`detour`) and its
# sidestep grows (FRUSTRATION).


def blockage(vel: FloatArray, heading: FloatArray, speed: FloatArray) -> FloatArray:
    """How far short of its preferred speed each walker makes along its way: 0 walking freely, 1 stopped
    (or pushed back). `heading` holds unit vectors of the way each one wants to go."""
    along = np.einsum("ij,ij->i", vel, heading)
    out: FloatArray = np.clip(1.0 - along / np.maximum(speed, 1e-9), 0.0, 1.0)
    return out


def detour(
    pos: FloatArray,
    direction: FloatArray,
    lane: FloatArray,
    blocked: FloatArray,
    agent_pos: FloatArray,
    agent_radius: FloatArray,
    radius: float,
    half_width: float,
) -> FloatArray:
    """The lane each human aims for: its own, shifted (in proportion to its blockage) to pass beside the
    nearest agent ahead that stands in its way, on whichever side of it is nearer and has room."""
    ahead = (agent_pos[None, :, 0] - pos[:, 0:1]) * direction[:, None]
    reach = radius + agent_radius + DETOUR_CLEARANCE  # centre distances that pass clear of each agent
    # In the way: ahead, and within reach of the band between the walker and its lane (it would cross it).
    agent_y = agent_pos[None, :, 1]
    low = np.minimum(pos[:, 1], lane)[:, None] - reach[None, :]
    high = np.maximum(pos[:, 1], lane)[:, None] + reach[None, :]
    in_way = (ahead > 0.0) & (ahead < DETOUR_RANGE) & (agent_y > low) & (agent_y < high)
    dist = np.where(in_way, ahead, np.inf)
    has = np.isfinite(dist.min(axis=1))
    if not np.any(has):
        return lane
    j = np.argmin(dist, axis=1)  # the nearest agent in the way (a human is never ahead of itself)
    right = agent_pos[j, 1] - direction * reach[j]  # a walker's right is −y walking +x, +y walking −x
    left = agent_pos[j, 1] + direction * reach[j]
    right_nearer = np.abs(right - pos[:, 1]) <= np.abs(left - pos[:, 1])
    near_first = np.where(right_nearer, right, left)
    far_first = np.where(right_nearer, left, right)
    limit = half_width - radius - DETOUR_WALL_ROOM
    pass_y = np.where(np.abs(near_first) <= limit, near_first, np.where(np.abs(far_first) <= limit, far_first, lane))
    out: FloatArray = np.where(has, lane + blocked * (pass_y - lane), lane)
    return out


def desired_velocity(pos: FloatArray, direction: FloatArray, lane: FloatArray, speed: FloatArray) -> FloatArray:
    """Each human's preferred velocity: its own speed toward a point on its lane a little way ahead."""
    aim = np.empty_like(pos)
    aim[:, 0] = direction * LANE_LOOKAHEAD
    aim[:, 1] = lane - pos[:, 1]
    norm = np.sqrt(np.einsum("ij,ij->i", aim, aim))
    out: FloatArray = aim * (speed / np.maximum(norm, 1e-9))[:, None]
    return out


def interaction(
    pos: FloatArray,
    vel: FloatArray,
    desired: FloatArray,
    radius: float,
    agent_pos: FloatArray,
    agent_vel: FloatArray,
    agent_radius: FloatArray,
    half_width: float,
    door_x: float | None,
    blocked: FloatArray | None = None,
) -> FloatArray:
    """The repulsive part of the social force per unit mass on each of n humans (m/s²).

    The driving part, (desired − vel)/TAU, is cheap and changes fastest, so the caller adds it every
    physics step while this part may be held over a few steps.

    `agent_*` lists every agent a human reacts to: the n humans themselves first (row i is human i, so the
    diagonal is skipped), then any others (the robot). Walls are the lines y = ±half_width and, while it
    is closed, the door line x = door_x. `blocked` (see `blockage`) makes a blocked walker sidestep harder.
    """
    n = pos.shape[0]
    accel = np.zeros_like(pos)
    # Component arrays (n humans × m agents) rather than (n, m, 2) stacks: far fewer, cheaper numpy calls.
    dx = pos[:, 0:1] - agent_pos[None, :, 0]  # from each agent to each human
    dy = pos[:, 1:2] - agent_pos[None, :, 1]
    # Elliptical potential: the other's step relative to this human over STEP_TIME (Johansson et al. 2007).
    sx = (agent_vel[None, :, 0] - vel[:, 0:1]) * STEP_TIME
    sy = (agent_vel[None, :, 1] - vel[:, 1:2]) * STEP_TIME
    qx = dx - sx
    qy = dy - sy
    dn = np.sqrt(dx * dx + dy * dy)
    qn = np.sqrt(qx * qx + qy * qy)
    s = dn + qn
    b = 0.5 * np.sqrt(np.maximum(s * s - (sx * sx + sy * sy), 1e-12))
    # The 1995 model treats pedestrians as points; measuring b from the bodies' surfaces keeps the force
    # scale right for discs of finite size. Overlaps are left to the physics, so the exponent is capped.
    magnitude = (V0 / SIGMA) * np.exp(np.minimum((radius + agent_radius)[None, :] - b, 0.05) / SIGMA)
    magnitude[np.arange(n), np.arange(n)] = 0.0
    coef = s / (4.0 * np.maximum(b, 1e-9))
    inv_dn = 1.0 / np.maximum(dn, 1e-9)
    inv_qn = 1.0 / np.maximum(qn, 1e-9)
    gx = coef * (dx * inv_dn + qx * inv_qn)
    gy = coef * (dy * inv_dn + qy * inv_qn)
    # |∇b| is 1 for a static neighbour; near the degenerate line of the ellipse it can blow up, so cap it.
    gnorm = np.sqrt(gx * gx + gy * gy)
    scale = magnitude / np.maximum(gnorm, 1.0)
    fx = gx * scale
    fy = gy * scale
    fnorm = gnorm * scale

    # Anisotropy: what is behind a pedestrian (outside ±100° of its desired direction) counts half.
    speed = np.sqrt(desired[:, 0] * desired[:, 0] + desired[:, 1] * desired[:, 1])
    inv_speed = 1.0 / np.maximum(speed, 1e-9)
    ex = (desired[:, 0] * inv_speed)[:, None]
    ey = (desired[:, 1] * inv_speed)[:, None]
    toward = -(fx * ex + fy * ey)
    weight = np.where(toward >= fnorm * COS_PHI, 1.0, C_BEHIND)
    accel[:, 0] += (fx * weight).sum(axis=1)
    accel[:, 1] += (fy * weight).sum(axis=1)
    # Evasion to the right: a pure potential pushes two people meeting head-on straight back, and they
    # freeze face to face. Real pedestrians step aside to their right, which also makes lanes form.
    # Only what is (nearly) dead ahead makes them step aside; anything off to one side the potential
    # already steers around.
    front = np.clip(toward / np.maximum(fnorm, 1e-9), 0.0, 1.0) ** 8
    # Where passing the obstacle on the right would not fit between it and the wall, step left instead.
    pass_y = agent_pos[None, :, 1] - ex * ((radius + agent_radius)[None, :] + 0.15)
    side = np.where(np.abs(pass_y) <= half_width - radius - 0.05, 1.0, -1.0)
    sidestep = SIDESTEP * (np.minimum(fnorm, 3.0) * side * front).sum(axis=1)
    if blocked is not None:
        sidestep *= 1.0 + FRUSTRATION * blocked
    accel[:, 0] += sidestep * ey[:, 0]
    accel[:, 1] -= sidestep * ex[:, 0]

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
    out: FloatArray = vel * scale[:, None]
    return out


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
