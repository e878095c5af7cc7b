"""A ROS 2 bag written here with mcap-ros2-support (nav_msgs/Odometry + a String action topic), read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer

from idipsc.demos.load import load_demos
from idipsc.demos.ros2 import read_ros2
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import SOCNAV

SEP = "=" * 80 + "\n"
ODOMETRY = SEP.join([
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
    "geometry_msgs/TwistWithCovariance twist\n",
    "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
    "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n",
    "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
])
STRING = "string data\n"
MS = 1_000_000

MAPPING = """
domain = "socnav"
[label]
topic = "/action"
[inputs]
robot_vel = { topic = "/odom", field = "twist.twist.linear" }
goal = { topic = "/odom", field = "pose.pose.position" }
target = { value = [1.0, 0.0] }
human_pos = { value = [[100.0, 0.0], [100.0, 0.0], [100.0, 0.0]] }
human_vel = { value = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]] }
human_present = { value = [false, false, false] }
door_open = { value = true }
door_pos = { value = [100.0, 0.0] }
"""


def _odom(k: int) -> dict[str, object]:
    v = 0.1 * k
    vec = {"x": v, "y": -v / 2, "z": 0.0}
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "odom"}, "child_frame_id": "base",
            "pose": {"pose": {"position": {"x": 10.0 - v, "y": 0.5, "z": 0.0},
                              "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                     "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": vec, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                      "covariance": [0.0] * 36}}


def _bag(path: Path, labels: list[tuple[int, str]]) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        odom = w.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY)
        string = w.register_msgdef("std_msgs/msg/String", STRING)
        events = [(50 * MS * k + 10 * MS, "/odom", k) for k in range(40)]  # 20 Hz from t = 10 ms
        events += [(t, "/action", a) for t, a in labels]
        for t, topic, payload in sorted(events, key=lambda e: (e[0], e[1])):
            if topic == "/odom":
                w.write_message(topic, odom, _odom(payload), log_time=t)  # type: ignore[arg-type]
            else:
                w.write_message(topic, string, {"data": payload}, log_time=t)
        w.finish()
    return path


def test_bag_through_mapping(tmp_path: Path) -> None:
    labels = [(0, "GoAlone")] + [(100 * MS * k + 20 * MS, "GoAlone" if k < 10 else "Halt") for k in range(18)]
    bag = _bag(tmp_path / "run.mcap", labels)
    (tmp_path / "map.toml").write_text(MAPPING)
    notes: list[Diagnostic] = []
    ex = read_ros2(bag, tmp_path / "map.toml", notes=notes)
    assert ex.domain == SOCNAV and len(ex) == 18  # the label at t=0 comes before any odometry: dropped
    assert len(notes) == 1 and "dropped 1" in notes[0].message
    # the label at 100k + 20 ms sees the odometry of 100k + 10 ms, i.e. message 2k
    k = np.arange(18)
    assert np.allclose(ex.inputs["robot_vel"], np.stack([0.2 * k, -0.1 * k], axis=1))
    assert np.allclose(ex.inputs["goal"][:, 0], 10.0 - 0.2 * k)
    assert np.allclose(ex.t, 0.1 * k + 0.02)  # seconds from the bag's first message (the label at 0)
    assert [SOCNAV.actions[a] for a in ex.next[9:12]] == ["GoAlone", "Halt", "Halt"]
    assert ex.prev[10] == 0 and ex.next[10] == 1 and ex.prev[0] == ex.next[0]
    same = load_demos(bag, SOCNAV, mapping=tmp_path / "map.toml")
    assert same.equals(ex)


def test_bag_mapping_errors(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "run.mcap", [(100 * MS, "GoAlone"), (200 * MS, "Jump")])
    (tmp_path / "map.toml").write_text(MAPPING)
    with pytest.raises(InputFileError, match="Jump"):
        read_ros2(bag, tmp_path / "map.toml")
    (tmp_path / "m2.toml").write_text(MAPPING.replace('"/odom", field = "twist.twist.linear"',
                                                      '"/odometry", field = "twist.twist.linear"'))
    with pytest.raises(InputFileError, match="/odometry"):
        read_ros2(bag, tmp_path / "m2.toml")
    (tmp_path / "m3.toml").write_text(MAPPING.replace("twist.twist.linear", "twist.linear"))
    with pytest.raises(InputFileError, match="no field"):
        read_ros2(bag, tmp_path / "m3.toml")
    (tmp_path / "m4.toml").write_text("[label\n")
    with pytest.raises(InputFileError, match="mapping"):
        read_ros2(bag, tmp_path / "m4.toml")
