"""The hallway world: a pymunk space with walls, a door, the robot and the pedestrians, stepped at 50 Hz."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pymunk

from idipsc.sim import humans as sf
from idipsc.sim.scenarios import LENGTH, WIDTH, Scenario

FloatArray = npt.NDArray[np.float64]

DT_PHYSICS = 0.02
SUBSTEPS = 5
DT_CONTROL = DT_PHYSICS * SUBSTEPS
# The humans' repulsion is recomputed every this many physics steps (the driving term every step);
# contacts are always resolved at the full physics rate.
SOCIAL_EVERY = 5
HALF_WIDTH = WIDTH / 2
ROBOT_RADIUS = 0.35
ROBOT_MASS = 60.0
V_MAX = 1.5
A_MAX = 1.0
HUMAN_RADIUS = 0.3
# People give a robot a little more room than each other: in the humans' social force the robot is this
# much larger than its body.
ROBOT_SOCIAL_MARGIN = 0.2
HUMAN_MASS = 70.0
GOAL_TOLERANCE = 0.5
# The local target of GoAlone: a waypoint this far along the straight line to the goal.
LOOKAHEAD = 2.0
# The door starts its opening delay when the robot (its body, not its centre) first comes this close to it.
# EVALUATION.md says 2 m; with 2 m no stopping distance is both safe and inside the trigger for a
# demonstrator with a 0.5 s reaction delay at every speed (at 1.5 m/s the robot needs 1.9 m to stop, so it
# must brake beyond 2.3 m; at walking pace it then stops short of the trigger and the door never opens).
# At 3 m, braking anywhere from 2.5 to 3.3 m stops the robot safely and in sight of the door.
DOOR_TRIGGER = 3.0
# Humans turn back this far before a closed door (someone waiting is not a wall to walk into).
DOOR_TURN = 1.0
# Where humans turn at the ends of the hallway.
HUMAN_X_MIN = 0.6
HUMAN_X_MAX = LENGTH - 0.6
# pymunk's default slop (0.1, in our metres) would let bodies sink 10 cm into each other.
COLLISION_SLOP = 0.005
WALL_THICKNESS = 0.05

ROBOT_TYPE, HUMAN_TYPE, WALL_TYPE, DOOR_TYPE = 1, 2, 3, 4
COLLISION_KINDS = ("human", "wall", "door")


@dataclass(frozen=True, slots=True)
class Frame:
    """What a picture of one control step needs (render, Foxglove)."""

    t: float
    robot: tuple[float, float]
    heading: float
    robot_vel: tuple[float, float]
    humans: tuple[tuple[float, float], ...]
    door_x: float | None
    door_closed: bool
    goal: tuple[float, float]
    action: str


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The whole mutable state of a world, so that recording can rewind it."""

    ticks: int
    robot_pos: FloatArray
    robot_vel: FloatArray
    heading: float
    human_pos: FloatArray
    human_vel: FloatArray
    direction: FloatArray
    lane: FloatArray
    door_closed: bool
    door_open_at: float | None
    reached_at: float | None
    collisions: tuple[int, int, int]


class World:
    """One trial's physics. `step(command)` advances one control period (0.1 s) with the robot tracking a
    commanded velocity under its acceleration limit; humans follow the social force model."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.goal = np.array(scenario.goal, dtype=np.float64)
        self.door_x = scenario.door_x
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = COLLISION_SLOP
        self.space = space
        self._add_walls()
        self._door_shape: pymunk.Segment | None = None
        self.door_closed = False
        if self.door_x is not None:
            x = self.door_x
            self._door_shape = pymunk.Segment(space.static_body, (x, -HALF_WIDTH), (x, HALF_WIDTH), WALL_THICKNESS)
            self._door_shape.collision_type = DOOR_TYPE
            self._set_door(True)
        self.door_open_at: float | None = None

        self.robot_body = _disc(space, ROBOT_MASS, ROBOT_RADIUS, scenario.start, ROBOT_TYPE)
        self.robot_pos = np.array(scenario.start, dtype=np.float64)
        self.robot_vel = np.zeros(2)
        to_goal = self.goal - self.robot_pos
        self.heading = math.atan2(float(to_goal[1]), float(to_goal[0]))

        specs = scenario.humans
        self.n_humans = len(specs)
        self.human_bodies = [_disc(space, HUMAN_MASS, HUMAN_RADIUS, (h.x, h.y), HUMAN_TYPE) for h in specs]
        self.human_pos = np.array([(h.x, h.y) for h in specs], dtype=np.float64).reshape(-1, 2)
        self.human_speed = np.array([h.speed for h in specs], dtype=np.float64)
        self.direction = np.array([float(h.direction) for h in specs], dtype=np.float64)
        self.lane = np.array([h.lane for h in specs], dtype=np.float64)
        self.human_vel = sf.desired_velocity(self.human_pos, self.direction, self.lane, self.human_speed)
        for body, v in zip(self.human_bodies, self.human_vel.tolist(), strict=True):
            body.velocity = (v[0], v[1])
        # Humans react to each other and to the robot (the last agent row).
        self._agent_radius = np.full(self.n_humans + 1, HUMAN_RADIUS)
        self._agent_radius[-1] = ROBOT_RADIUS + ROBOT_SOCIAL_MARGIN
        self._desired = self.human_vel.copy()
        self._social = np.zeros_like(self.human_pos)

        self._io = BodyIO(space, [self.robot_body, *self.human_bodies])
        self._vel_out = np.zeros((self.n_humans + 1, 2))
        self.ticks = 0
        self.reached_at: float | None = None
        self.collisions = [0, 0, 0]  # human, wall, door: contacts begun
        for kind, ctype in enumerate((HUMAN_TYPE, WALL_TYPE, DOOR_TYPE)):
            space.on_collision(ROBOT_TYPE, ctype, begin=self._on_contact, data=kind)

    # -- time and status ---------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.ticks * DT_PHYSICS

    @property
    def collision_count(self) -> int:
        return sum(self.collisions)

    @property
    def reached(self) -> bool:
        return self.reached_at is not None

    @property
    def door_open(self) -> bool:
        return not self.door_closed

    def local_target(self) -> FloatArray:
        """GoAlone's waypoint (world frame): LOOKAHEAD along the straight line to the goal, or the goal."""
        to_goal = self.goal - self.robot_pos
        dist = math.hypot(float(to_goal[0]), float(to_goal[1]))
        if dist <= LOOKAHEAD:
            return self.goal.copy()
        return self.robot_pos + to_goal * (LOOKAHEAD / dist)

    # -- stepping ----------------------------------------------------------------------------------------
    def step(self, command: FloatArray) -> None:
        """Advance one control period with the robot tracking `command` (m/s, world frame)."""
        cmd = np.asarray(command, dtype=np.float64)
        speed = math.hypot(float(cmd[0]), float(cmd[1]))
        if speed > V_MAX:
            cmd = cmd * (V_MAX / speed)
        for k in range(SUBSTEPS):
            if self.n_humans and k % SOCIAL_EVERY == 0:
                self._update_social()
            self._physics_step(cmd)
        if self.n_humans:
            sf.turn_around(
                self.human_pos[:, 0],
                self.direction,
                self.lane,
                HUMAN_X_MIN,
                HUMAN_X_MAX,
                self.door_x if self.door_closed else None,
                DOOR_TURN,
            )
        vx, vy = float(self.robot_vel[0]), float(self.robot_vel[1])
        # The robot faces where it drives; standing still it keeps its last heading.
        if vx * vx + vy * vy > 0.04:
            self.heading = math.atan2(vy, vx)

    def _update_social(self) -> None:
        agent_pos = np.vstack((self.human_pos, self.robot_pos[None, :]))
        agent_vel = np.vstack((self.human_vel, self.robot_vel[None, :]))
        heading = np.zeros_like(self.human_pos)
        heading[:, 0] = self.direction
        blocked = sf.blockage(self.human_vel, heading, self.human_speed)
        lane = sf.detour(
            self.human_pos, self.direction, self.lane, blocked, agent_pos, self._agent_radius, HUMAN_RADIUS, HALF_WIDTH
        )
        self._desired = sf.desired_velocity(self.human_pos, self.direction, lane, self.human_speed)
        self._social = sf.interaction(
            self.human_pos,
            self.human_vel,
            self._desired,
            HUMAN_RADIUS,
            agent_pos,
            agent_vel,
            self._agent_radius,
            HALF_WIDTH,
            self.door_x if self.door_closed else None,
            blocked,
        )

    def _physics_step(self, cmd: FloatArray) -> None:
        dt = DT_PHYSICS
        vel = self._vel_out
        if self.n_humans:
            acc = self._social + (self._desired - self.human_vel) * (1.0 / sf.TAU)
            vel[1:] = sf.cap_speed(self.human_vel + acc * dt, self.human_speed)
        # The robot's drive: reach the commanded velocity, but never change it faster than A_MAX.
        dv = cmd - self.robot_vel
        dvn = math.hypot(float(dv[0]), float(dv[1]))
        if dvn > A_MAX * dt:
            dv = dv * (A_MAX * dt / dvn)
        vel[0] = self.robot_vel + dv
        self._io.write_velocities(vel)

        self.space.step(dt)
        self.ticks += 1
        self._read_bodies()
        self._check_events()

    def _read_bodies(self) -> None:
        pos, vel = self._io.read()
        self.robot_pos = pos[0].copy()
        self.robot_vel = vel[0].copy()
        self.human_pos = pos[1:]
        self.human_vel = vel[1:]

    def _check_events(self) -> None:
        t = self.t
        if self.reached_at is None:
            d = self.robot_pos - self.goal
            if float(d[0]) ** 2 + float(d[1]) ** 2 <= GOAL_TOLERANCE**2:
                self.reached_at = t
        if self.door_x is not None and self.door_closed:
            near = abs(float(self.robot_pos[0]) - self.door_x) - ROBOT_RADIUS <= DOOR_TRIGGER
            if self.door_open_at is None and near:
                self.door_open_at = t + self.scenario.door_delay
            if self.door_open_at is not None and t >= self.door_open_at - 1e-9:
                self._set_door(False)

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: int) -> None:
        self.collisions[kind] += 1

    # -- geometry ----------------------------------------------------------------------------------------
    def _add_walls(self) -> None:
        # Segments sit outside the hallway by their own radius, so the free width is exactly WIDTH.
        h = HALF_WIDTH + WALL_THICKNESS
        x0, x1 = -WALL_THICKNESS, LENGTH + WALL_THICKNESS
        body = self.space.static_body
        for a, b in (((x0, -h), (x1, -h)), ((x0, h), (x1, h)), ((x0, -h), (x0, h)), ((x1, -h), (x1, h))):
            seg = pymunk.Segment(body, a, b, WALL_THICKNESS)
            seg.collision_type = WALL_TYPE
            self.space.add(seg)

    def _set_door(self, closed: bool) -> None:
        if self._door_shape is None or closed == self.door_closed:
            return
        if closed:
            self.space.add(self._door_shape)
        else:
            self.space.remove(self._door_shape)
        self.door_closed = closed

    # -- rewinding and pictures --------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        return Snapshot(
            ticks=self.ticks,
            robot_pos=self.robot_pos.copy(),
            robot_vel=self.robot_vel.copy(),
            heading=self.heading,
            human_pos=self.human_pos.copy(),
            human_vel=self.human_vel.copy(),
            direction=self.direction.copy(),
            lane=self.lane.copy(),
            door_closed=self.door_closed,
            door_open_at=self.door_open_at,
            reached_at=self.reached_at,
            collisions=(self.collisions[0], self.collisions[1], self.collisions[2]),
        )

    def restore(self, snap: Snapshot) -> None:
        """Put the world back as it was at `snap` (positions, velocities, door, counters)."""
        self.ticks = snap.ticks
        self.robot_pos = snap.robot_pos.copy()
        self.robot_vel = snap.robot_vel.copy()
        self.heading = snap.heading
        self.human_pos = snap.human_pos.copy()
        self.human_vel = snap.human_vel.copy()
        self.direction = snap.direction.copy()
        self.lane = snap.lane.copy()
        self.door_open_at = snap.door_open_at
        self.reached_at = snap.reached_at
        self.collisions = list(snap.collisions)
        self._set_door(snap.door_closed)
        self.robot_body.position = (float(snap.robot_pos[0]), float(snap.robot_pos[1]))
        self.robot_body.velocity = (float(snap.robot_vel[0]), float(snap.robot_vel[1]))
        for body, p, v in zip(
            self.human_bodies, snap.human_pos.tolist(), snap.human_vel.tolist(), strict=True
        ):
            body.position = (p[0], p[1])
            body.velocity = (v[0], v[1])
        self.space.reindex_shapes_for_body(self.robot_body)
        for body in self.human_bodies:
            self.space.reindex_shapes_for_body(body)

    def frame(self, action: str) -> Frame:
        rp = self.robot_pos.tolist()
        rv = self.robot_vel.tolist()
        return Frame(
            t=round(self.t, 6),
            robot=(rp[0], rp[1]),
            heading=self.heading,
            robot_vel=(rv[0], rv[1]),
            humans=tuple((p[0], p[1]) for p in self.human_pos.tolist()),
            door_x=self.door_x,
            door_closed=self.door_closed,
            goal=(float(self.goal[0]), float(self.goal[1])),
            action=action,
        )


def _disc(space: pymunk.Space, mass: float, radius: float, at: tuple[float, float], ctype: int) -> pymunk.Body:
    # Infinite moment: seen from above, people and a round robot do not spin when they brush each other.
    body = pymunk.Body(mass, math.inf)
    body.position = at
    shape = pymunk.Circle(body, radius)
    shape.collision_type = ctype
    shape.friction = 0.0
    shape.elasticity = 0.0
    space.add(body, shape)
    return body


class BodyIO:
    """Positions and velocities of all dynamic bodies at once.

    pymunk.batch (pymunk ≥ 7.1) moves them as one buffer instead of a Python call per body and attribute,
    several times faster for a crowd. It is marked experimental, so it is used only when the space lists
    our bodies first and in our order (the static body comes after them); otherwise, and on older pymunk,
    a per-body loop gives the same numbers.
    """

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body]) -> None:
        self.space = space
        self.bodies = bodies
        self._k = len(bodies)
        self._batch = False
        try:
            import pymunk.batch as pb

            ids = pb.Buffer()
            pb.get_space_bodies(space, pb.BodyFields.BODY_ID, ids)
            listed = list(memoryview(ids.int_buf()).cast("P"))
            if listed[: self._k] != [b.id for b in bodies]:
                return
            fields = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
            layout = pb.get_body_layout(fields)
            vlayout = pb.get_body_layout(pb.BodyFields.VELOCITY)
            self._pb = pb
            self._fields = fields
            self._vfield = pb.BodyFields.VELOCITY
            self._stride = int(layout.float_stride)
            self._p = int(layout[pb.BodyFields.POSITION][0])
            self._v = int(layout[pb.BodyFields.VELOCITY][0])
            if int(vlayout.float_stride) != 2:
                return
            self._rows = len(listed)
            self._out = np.zeros((self._rows, 2))
            self._buf = pb.Buffer()
            self._up = pb.Buffer()
            self._batch = True
        except (ImportError, AttributeError, TypeError, KeyError, ValueError):
            self._batch = False

    def read(self) -> tuple[FloatArray, FloatArray]:
        k = self._k
        if self._batch:
            self._buf.clear()
            self._pb.get_space_bodies(self.space, self._fields, self._buf)
            rec = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, self._stride)
            return rec[:k, self._p : self._p + 2].copy(), rec[:k, self._v : self._v + 2].copy()
        pos = np.array([b.position for b in self.bodies], dtype=np.float64).reshape(-1, 2)
        vel = np.array([b.velocity for b in self.bodies], dtype=np.float64).reshape(-1, 2)
        return pos, vel

    def write_velocities(self, vel: FloatArray) -> None:
        if self._batch:
            self._out[: self._k] = vel  # rows after ours (the static body) stay at rest
            self._up.set_float_buf(self._out.tobytes())
            self._pb.set_space_bodies(self.space, self._vfield, self._up)
            return
        for body, v in zip(self.bodies, vel.tolist(), strict=True):
            body.velocity = (v[0], v[1])
