"""Drawing a trial with Pillow: an animated GIF of every step, or one PNG of the whole trajectory."""

from __future__ import annotations

import io
import itertools
import math
from collections.abc import Sequence
from pathlib import Path

from PIL import Image, ImageDraw

from idipsc.fileio import write_atomic
from idipsc.sim.foxglove import ACTION_COLORS
from idipsc.sim.scenarios import LENGTH
from idipsc.sim.world import HALF_WIDTH, HUMAN_RADIUS, ROBOT_RADIUS, Frame

SCALE = 30  # pixels per metre
MARGIN = 12
_BG = (250, 250, 248)
_WALL = (60, 60, 60)
_HUMAN = (140, 140, 155)
_TRAIL = (200, 200, 210)
_DOOR = (140, 90, 40)
_GOAL = (50, 170, 80)


def _rgb(action: str) -> tuple[int, int, int]:
    r, g, b = ACTION_COLORS.get(action, (0.5, 0.5, 0.5))
    return int(r * 255), int(g * 255), int(b * 255)


def _px(x: float, y: float) -> tuple[float, float]:
    # Image y grows downward; the hallway's +y (the robot's left) is drawn up.
    return MARGIN + x * SCALE, MARGIN + (HALF_WIDTH - y) * SCALE


def _size() -> tuple[int, int]:
    return int(2 * MARGIN + LENGTH * SCALE), int(2 * MARGIN + 2 * HALF_WIDTH * SCALE) + 16


def _circle(d: ImageDraw.ImageDraw, x: float, y: float, r: float, fill: tuple[int, int, int]) -> None:
    cx, cy = _px(x, y)
    d.ellipse((cx - r * SCALE, cy - r * SCALE, cx + r * SCALE, cy + r * SCALE), fill=fill)


def _hallway(d: ImageDraw.ImageDraw, f: Frame) -> None:
    x0, y0 = _px(0.0, HALF_WIDTH)
    x1, y1 = _px(LENGTH, -HALF_WIDTH)
    d.line((x0, y0, x1, y0), fill=_WALL, width=3)
    d.line((x0, y1, x1, y1), fill=_WALL, width=3)
    gx, gy = _px(*f.goal)
    d.rectangle((gx - 4, gy - 4, gx + 4, gy + 4), outline=_GOAL, width=2)
    if f.door_x is not None:
        dx, _ = _px(f.door_x, 0.0)
        if f.door_closed:
            d.line((dx, y0, dx, y1), fill=_DOOR, width=4)
        else:
            d.line((dx, y0, dx, y0 + 6), fill=_DOOR, width=4)
            d.line((dx, y1 - 6, dx, y1), fill=_DOOR, width=4)


def _robot(d: ImageDraw.ImageDraw, f: Frame) -> None:
    color = _rgb(f.action)
    _circle(d, f.robot[0], f.robot[1], ROBOT_RADIUS, color)
    hx = f.robot[0] + ROBOT_RADIUS * 1.6 * math.cos(f.heading)
    hy = f.robot[1] + ROBOT_RADIUS * 1.6 * math.sin(f.heading)
    d.line((*_px(*f.robot), *_px(hx, hy)), fill=(20, 20, 20), width=2)


def _caption(d: ImageDraw.ImageDraw, text: str) -> None:
    _, h = _size()
    d.text((MARGIN, h - 16), text, fill=(30, 30, 30))


def draw_frame(f: Frame) -> Image.Image:
    """One step: hallway, door, humans, and the robot in its action's colour."""
    img = Image.new("RGB", _size(), _BG)
    d = ImageDraw.Draw(img)
    _hallway(d, f)
    for x, y in f.humans:
        _circle(d, x, y, HUMAN_RADIUS, _HUMAN)
    _robot(d, f)
    _caption(d, f"t = {f.t:5.1f} s   {f.action}")
    return img


def draw_trajectory(frames: Sequence[Frame]) -> Image.Image:
    """The whole trial in one picture: human trails, the robot's path coloured by action, final poses."""
    last = frames[-1]
    img = Image.new("RGB", _size(), _BG)
    d = ImageDraw.Draw(img)
    _hallway(d, last)
    n = len(last.humans)
    for i in range(n):
        pts = [_px(*f.humans[i]) for f in frames if len(f.humans) == n]
        if len(pts) > 1:
            d.line(pts, fill=_TRAIL, width=1)
    for a, b in itertools.pairwise(frames):
        d.line((*_px(*a.robot), *_px(*b.robot)), fill=_rgb(a.action), width=3)
    for x, y in last.humans:
        _circle(d, x, y, HUMAN_RADIUS, _HUMAN)
    _robot(d, last)
    _caption(d, f"t = {last.t:.1f} s")
    x, y = MARGIN + 90, _size()[1] - 16
    for action in ACTION_COLORS:  # the legend, each action in its own colour
        d.text((x, y), action, fill=_rgb(action))
        x += 8 * len(action) + 16
    return img


def render(frames: Sequence[Frame], path: str | Path, *, every: int = 1) -> None:
    """Write `path`: `.gif` animates the steps (every `every`-th, at real time), `.png` draws the path."""
    if not frames:
        raise ValueError("nothing to draw: the trial has no steps")
    suffix = Path(path).suffix.lower()
    buf = io.BytesIO()
    if suffix == ".gif":
        images = [draw_frame(f) for f in frames[::every]]
        images[0].save(
            buf, format="GIF", save_all=True, append_images=images[1:], duration=100 * every, loop=0, optimize=False
        )
    elif suffix == ".png":
        draw_trajectory(frames).save(buf, format="PNG")
    else:
        raise ValueError(f"cannot render to {suffix or 'a file without extension'!r}: use .gif or .png")
    write_atomic(path, buf.getvalue())
