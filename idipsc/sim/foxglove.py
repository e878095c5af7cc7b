"""Foxglove visualization: `foxglove.SceneUpdate` JSON messages (walls, door, humans, robot by action)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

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


# -- the schema: the parts of Foxglove's published foxglove.SceneUpdate jsonschema these messages use, with
# its titles and field names (Foxglove recognizes the schema by name; its fields are all optional).
def _num() -> dict[str, object]:
    return {"type": "number"}


def _obj(title: str, props: dict[str, object]) -> dict[str, object]:
    return {"title": title, "type": "object", "properties": props}


def _arr(items: dict[str, object]) -> dict[str, object]:
    return {"type": "array", "items": items}


def _time(title: str) -> dict[str, object]:
    return {
        "type": "object",
        "title": title,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
    }


def scene_schema() -> dict[str, object]:
    vec3 = _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})
    point = _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})
    quat = _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})
    pose = _obj("foxglove.Pose", {"position": vec3, "orientation": quat})
    color = _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})
    line_type = {
        "title": "foxglove.LineType",
        "oneOf": [
            {"title": "LINE_STRIP", "const": 0},
            {"title": "LINE_LOOP", "const": 1},
            {"title": "LINE_LIST", "const": 2},
        ],
    }
    entity = _obj(
        "foxglove.SceneEntity",
        {
            "timestamp": _time("time"),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": {
                "type": "object",
                "title": "duration",
                "properties": {
                    "sec": {"type": "integer"},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
                },
            },
            "frame_locked": {"type": "boolean"},
            "metadata": _arr(_obj("foxglove.KeyValuePair", {"key": {"type": "string"}, "value": {"type": "string"}})),
            "arrows": _arr(
                _obj(
                    "foxglove.ArrowPrimitive",
                    {
                        "pose": pose,
                        "shaft_length": _num(),
                        "shaft_diameter": _num(),
                        "head_length": _num(),
                        "head_diameter": _num(),
                        "color": color,
                    },
                )
            ),
            "cubes": _arr(_obj("foxglove.CubePrimitive", {"pose": pose, "size": vec3, "color": color})),
            "cylinders": _arr(
                _obj(
                    "foxglove.CylinderPrimitive",
                    {"pose": pose, "size": vec3, "bottom_scale": _num(), "top_scale": _num(), "color": color},
                )
            ),
            "lines": _arr(
                _obj(
                    "foxglove.LinePrimitive",
                    {
                        "type": line_type,
                        "pose": pose,
                        "thickness": _num(),
                        "scale_invariant": {"type": "boolean"},
                        "points": _arr(point),
                        "color": color,
                        "colors": _arr(color),
                        "indices": _arr({"type": "integer", "minimum": 0}),
                    },
                )
            ),
            "texts": _arr(
                _obj(
                    "foxglove.TextPrimitive",
                    {
                        "pose": pose,
                        "billboard": {"type": "boolean"},
                        "font_size": _num(),
                        "scale_invariant": {"type": "boolean"},
                        "color": color,
                        "text": {"type": "string"},
                    },
                )
            ),
        },
    )
    deletion = _obj(
        "foxglove.SceneEntityDeletion",
        {
            "timestamp": _time("time"),
            "type": {
                "title": "foxglove.SceneEntityDeletionType",
                "oneOf": [{"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}],
            },
            "id": {"type": "string"},
        },
    )
    return {
        "title": SCHEMA_NAME,
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {"deletions": _arr(deletion), "entities": _arr(entity)},
    }


def scene_schema_bytes() -> bytes:
    return json.dumps(scene_schema(), sort_keys=True, separators=(",", ":")).encode("utf-8")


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


def _entity(eid: str, t: float, **prims: object) -> dict[str, object]:
    return {"timestamp": _stamp(t), "frame_id": FRAME_ID, "id": eid, "frame_locked": False, **prims}


def scene_update(frame: Frame, t: float) -> dict[str, object]:
    """One SceneUpdate: the hallway (walls, door while closed, goal), the humans, and the robot coloured
    by the action it executes, with a heading arrow and the action's name."""
    h = HALF_WIDTH
    walls = {
        "type": 2,
        "pose": _pose(0.0, 0.0),
        "thickness": 0.08,
        "scale_invariant": False,
        "points": [{"x": x, "y": y, "z": 0.0} for x, y in ((0.0, -h), (LENGTH, -h), (0.0, h), (LENGTH, h))],
        "color": _color(_WALL),
    }
    hall: dict[str, object] = {"lines": [walls]}
    cubes = [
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
                "size": {"x": 0.1, "y": 2 * h, "z": 1.0},
                "color": _color(_DOOR, 1.0 if frame.door_closed else 0.15),
            }
        )
    hall["cubes"] = cubes
    color = ACTION_COLORS.get(frame.action, _HUMAN)
    rx, ry = frame.robot
    robot = {
        "cylinders": [_disc(rx, ry, ROBOT_RADIUS, 0.5, color)],
        "arrows": [
            {
                "pose": _pose(rx, ry, 0.55, frame.heading),
                "shaft_length": 0.5,
                "shaft_diameter": 0.06,
                "head_length": 0.2,
                "head_diameter": 0.15,
                "color": _color(color),
            }
        ],
        "texts": [
            {
                "pose": _pose(rx, ry, 1.0),
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": _color(color),
                "text": frame.action,
            }
        ],
        "metadata": [{"key": "action", "value": frame.action}],
    }
    humans = {"cylinders": [_disc(x, y, HUMAN_RADIUS, 1.7, _HUMAN) for x, y in frame.humans]}
    return {
        "deletions": [],
        "entities": [_entity("hallway", t, **hall), _entity("humans", t, **humans), _entity("robot", t, **robot)],
    }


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
