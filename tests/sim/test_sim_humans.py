"""The pedestrians' blockage and detour: walkers that cannot walk on pick a side of what is in their way."""

from __future__ import annotations

import numpy as np

from idipsc.sim import humans as sf

HEADING = np.array([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
SPEED = np.array([1.0, 1.5, 1.0])


def test_blockage_is_the_share_of_preferred_speed_not_made_along_the_way() -> None:
    vel = np.array([[1.0, 0.3], [0.0, 0.0], [0.5, 0.0]])  # free; stopped; pushed back (walking −x)
    assert np.allclose(sf.blockage(vel, HEADING, SPEED), [0.0, 1.0, 1.0])
    assert np.allclose(sf.blockage(np.array([[0.75, 0.0]]), HEADING[:1], np.array([1.5])), [0.5])


def _detour(y: float, lane: float, blocked: float, agent: tuple[float, float]) -> float:
    pos = np.array([[0.0, y]])
    agents = np.array([[0.0, y], agent])  # the walker itself first, as the world passes it
    radius = np.array([0.3, 0.55])
    out = sf.detour(pos, np.array([1.0]), np.array([lane]), np.array([blocked]), agents, radius, 0.3, 1.75)
    return float(out[0])


def test_a_free_walker_keeps_its_lane_whatever_is_ahead() -> None:
    assert _detour(0.0, 0.2, 0.0, (1.0, 0.0)) == 0.2


def test_a_blocked_walker_aims_past_the_nearer_side_of_what_is_in_its_way() -> None:
    reach = 0.3 + 0.55 + sf.DETOUR_CLEARANCE
    # Slightly right of the robot (walking +x, right is −y): pass it on the right.
    assert np.isclose(_detour(-0.1, 0.0, 1.0, (1.0, 0.0)), -reach)
    # Half blocked: half way from its lane to the pass point.
    assert np.isclose(_detour(-0.1, 0.0, 0.5, (1.0, 0.0)), -reach / 2)
    # No room between the robot and the wall on the nearer side: the other side.
    assert np.isclose(_detour(-1.0, -1.0, 1.0, (1.0, -0.8)), -0.8 + reach)
    # Its lane lies beyond the robot: the robot is in its way even though it is not straight ahead.
    assert np.isclose(_detour(-0.9, 0.9, 1.0, (1.0, 0.0)), -reach)
    # Behind it or far ahead, nothing is in its way.
    assert _detour(0.0, 0.0, 1.0, (-1.0, 0.0)) == 0.0
    assert _detour(0.0, 0.0, 1.0, (sf.DETOUR_RANGE + 0.5, 0.0)) == 0.0
