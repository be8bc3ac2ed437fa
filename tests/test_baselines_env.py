"""Planners in the real MJX env (not the test harness): head-on pair and a sphere on the path."""

import numpy as np
import pytest

from panodp_mjx.studies import episode
from panodp_mjx.config import DynamicsConfig, EvalConfig
from panodp_mjx.controllers import make
from panodp_mjx.world import Obstacle, build_world

# 25 s: the frozen D-CBF (rates 3, 1 /s) resolves the head-on pair slowly; one drone arrives after 14 s
EV = EvalConfig(speed_mps=2.0, episode_s=25.0)
DYN = DynamicsConfig(disturbance_std_mps2=0.0, wind_std_mps=(0.0, 0.0, 0.0))


def _head_on():
    start = np.array([[0.0, 0.0, 2.0], [10.0, 0.01, 2.0]])
    return build_world(start, start[::-1].copy())


def _sphere():
    start = np.array([[0.0, 0.0, 2.0]])
    return build_world(start, np.array([[12.0, 0.0, 2.0]]), obstacles=[Obstacle("sphere", (6.0, 0.1, 2.0), (1.0,))])


@pytest.mark.parametrize("name", ["dcbf", "orca"])
def test_planner_avoids_and_arrives_in_mjx_env(name):
    ctrl = make(name)
    for world in (_head_on(), _sphere()):
        res = episode.run_episode(world, ctrl, seed=0, dyn=DYN, ev=EV, progress=False)
        assert res.metrics["sr"] == 1.0, (name, res.metrics)
        assert res.metrics["arrival"] == 1.0, (name, res.metrics)


def test_goal_controller_collides_head_on():
    """The reference without avoidance must fail the same scene (the test above can fail)."""
    res = episode.run_episode(_head_on(), make("goal"), seed=0, dyn=DYN, ev=EV, progress=False)
    assert res.metrics["sr"] == 0.0
