"""Foxglove visualization: `foxglove.SceneUpdate` JSON messages (walls, door, humans, robot by action)."""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from importlib import resources

from idipsc.demos.mcap_format import ExtraChannel
from idipsc.sim.scenarios import LENGTH
from idipsc.sim.world import HALF_WIDTH, HUMAN_RADIUS, ROBOT_RADIUS, Frame

TOPIC = "/idips/scene"
SCHEMA_NAME = "foxglove.SceneUpdate"
FRAME_ID = "hallway"

# One colour per action, as in the paper's timeline figure: go green, halt red, follow blue, pass orange.
ACTION_COLORS: dict[str, tuple[float, float, float]] = {
    "GoAlone": (0.20, 0.70, 0.30),
    "Halt": (0.85, 0.20, 0.20),
    "Follow": (0.20, 0.45, 0.85),
    "Pass": (0.95, 0.60, 0.10),
}
_HUMAN = (0.55, 0.55, 0.60)
_WALL = (0.25, 0.25, 0.25)
_DOOR = (0.55, 0.35, 0.15)
_GOAL = (0.20, 0.70, 0.30)


# -- the schema: Foxglove's official file, shipped in the package (idipsc/_schemas/foxglove, MIT). Its
# every property is required, so the messages below carry every field, empty lists included.
def scene_schema_text() -> str:
    """The official `foxglove.SceneUpdate` JSON schema, as Foxglove publishes it."""
    return (resources.files("idipsc") / "_schemas" / "foxglove" / "SceneUpdate.json").read_text(encoding="utf-8")


def scene_schema() -> dict[str, object]:
    schema: dict[str, object] = json.loads(scene_schema_text())
    return schema


@functools.cache
def scene_schema_bytes() -> bytes:
    """The schema as stored in the file: the same JSON document without its indentation (half the size)."""
    return json.dumps(scene_schema(), separators=(",", ":"), ensure_ascii=False).encode("utf-8")


# -- messages -----------------------------------------------------------------------------------------
def _r(x: float) -> float:
    return round(float(x), 4)


def _color(rgb: tuple[float, float, float], a: float = 1.0) -> dict[str, float]:
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": a}


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> dict[str, object]:
    return {
        "position": {"x": _r(x), "y": _r(y), "z": _r(z)},
        "orientation": {"x": 0.0, "y": 0.0, "z": _r(math.sin(yaw / 2)), "w": _r(math.cos(yaw / 2))},
    }


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _disc(x: float, y: float, radius: float, height: float, rgb: tuple[float, float, float]) -> dict[str, object]:
    return {
        "pose": _pose(x, y, height / 2),
        "size": {"x": 2 * radius, "y": 2 * radius, "z": height},
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": _color(rgb),
    }


# A SceneEntity's primitive lists, all of them required by the schema (empty when an entity has none).
PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
_STILL = {"sec": 0, "nsec": 0}  # lifetime 0: shown until the next update replaces the entity


def _entity(
    eid: str, t: float, *, metadata: Sequence[tuple[str, str]] = (), **prims: list[dict[str, object]]
) -> dict[str, object]:
    unknown = set(prims) - set(PRIMITIVES)
    if unknown:
        raise ValueError(f"not SceneEntity primitives: {', '.join(sorted(unknown))}")
    return {
        "timestamp": _stamp(t),
        "frame_id": FRAME_ID,
        "id": eid,
        "lifetime": dict(_STILL),
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in metadata],
        **{name: prims.get(name, []) for name in PRIMITIVES},
    }


def _walls() -> dict[str, object]:
    h = HALF_WIDTH
    return {
        "type": 2,  # LINE_LIST: the two walls as two segments
        "pose": _pose(0.0, 0.0),
        "thickness": 0.08,
        "scale_invariant": False,
        "points": [{"x": x, "y": y, "z": 0.0} for x, y in ((0.0, -h), (LENGTH, -h), (0.0, h), (LENGTH, h))],
        "color": _color(_WALL),
        "colors": [],  # empty: every point takes `color`
        "indices": [],  # empty: the points in order
    }


def _hallway(frame: Frame, t: float) -> dict[str, object]:
    """The walls, the goal and the door (faded once open)."""
    cubes: list[dict[str, object]] = [
        {
            "pose": _pose(frame.goal[0], frame.goal[1], 0.01),
            "size": {"x": 0.3, "y": 0.3, "z": 0.02},
            "color": _color(_GOAL, 0.6),
        }
    ]
    if frame.door_x is not None:
        cubes.append(
            {
                "pose": _pose(frame.door_x, 0.0, 0.5),
                "size": {"x": 0.1, "y": 2 * HALF_WIDTH, "z": 1.0},
                "color": _color(_DOOR, 1.0 if frame.door_closed else 0.15),
            }
        )
    return _entity("hallway", t, lines=[_walls()], cubes=cubes)


def _robot(frame: Frame, t: float) -> dict[str, object]:
    """The robot coloured by the action it executes, with a heading arrow and the action's name."""
    color = ACTION_COLORS.get(frame.action, _HUMAN)
    rx, ry = frame.robot
    arrow: dict[str, object] = {
        "pose": _pose(rx, ry, 0.55, frame.heading),
        "shaft_length": 0.5,
        "shaft_diameter": 0.06,
        "head_length": 0.2,
        "head_diameter": 0.15,
        "color": _color(color),
    }
    text: dict[str, object] = {
        "pose": _pose(rx, ry, 1.0),
        "billboard": True,
        "font_size": 14.0,
        "scale_invariant": True,
        "color": _color(color),
        "text": frame.action,
    }
    return _entity(
        "robot",
        t,
        metadata=[("action", frame.action)],
        cylinders=[_disc(rx, ry, ROBOT_RADIUS, 0.5, color)],
        arrows=[arrow],
        texts=[text],
    )


def scene_update(frame: Frame, t: float) -> dict[str, object]:
    """One SceneUpdate: the hallway, the humans, and the robot; every field of the schema is present."""
    humans = _entity("humans", t, cylinders=[_disc(x, y, HUMAN_RADIUS, 1.7, _HUMAN) for x, y in frame.humans])
    return {"deletions": [], "entities": [_hallway(frame, t), humans, _robot(frame, t)]}


def scene_update_bytes(frame: Frame, t: float) -> bytes:
    return json.dumps(scene_update(frame, t), separators=(",", ":")).encode("utf-8")


def scene_channel(messages: Sequence[tuple[int, bytes]]) -> ExtraChannel:
    """The `/idips/scene` channel for the demos writer."""
    return ExtraChannel(
        topic=TOPIC,
        schema_name=SCHEMA_NAME,
        schema_encoding="jsonschema",
        schema_data=scene_schema_bytes(),
        message_encoding="json",
        messages=tuple(messages),
    )
