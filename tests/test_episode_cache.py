"""Compiled rollouts are shared across the maps and speeds of one configuration, with identical results."""

import dataclasses

import numpy as np
import pytest

from panodp_mjx.studies import episode
from panodp_mjx.sim import layouts
from panodp_mjx.config import DynamicsConfig, EvalConfig, SceneConfig
from panodp_mjx.controllers.goal import GoalController

EV = EvalConfig(episode_s=2.0)
DYN = DynamicsConfig()


@dataclasses.dataclass(frozen=True, eq=False)
class CountingGoal(GoalController):
    """The goal controller, counting how often its act is traced (one trace per compile of a rollout)."""

    traces: list = dataclasses.field(default_factory=list)

    def act(self, carry, obs, rng):
        self.traces.append(1)
        return super().act(carry, obs, rng)


def _world(seed, n=6, density=1.0):
    return layouts.make_scene(SceneConfig(n_agents=n, density=density, seed=seed), DYN)


@pytest.mark.slow  # three maps compiled and flown twice: end to end
def test_maps_of_one_configuration_share_one_compile_and_match_uncached_runs():
    cache, ctrl = episode.RolloutCache(), CountingGoal()
    worlds = [_world(s) for s in (0, 1, 2)]
    assert not np.allclose(worlds[0].model.geom_pos, worlds[1].model.geom_pos)  # really different maps
    cached = [episode.run_episode(w, ctrl, seed=i, dyn=DYN, ev=EV, progress=False, cache=cache)
              for i, w in enumerate(worlds)]
    cached.append(episode.run_episode(worlds[0], ctrl, seed=0, dyn=DYN,
                                      ev=dataclasses.replace(EV, speed_mps=1.5), progress=False, cache=cache))
    assert cache.compiles == 1
    assert len(ctrl.traces) == 1, "a later map re-traced the rollout (a map-specific static field leaked into jit)"
    fresh = episode.run_episode(worlds[1], GoalController(), seed=1, dyn=DYN, ev=EV, progress=False)
    for k in ("sr", "cr", "mfct", "arrival", "speed"):
        np.testing.assert_allclose(cached[1].metrics[k], fresh.metrics[k], rtol=1e-6, atol=1e-6)


@pytest.mark.slow  # two episode compiles: end to end
def test_different_obstacle_counts_do_not_share_a_compile():
    # a has the structure of the maps above (density 1): its rollout is the one the session's compilation cache
    # already holds; b (density 2) has more obstacles and must get its own compile.
    a, b = _world(0, density=1.0), _world(0, density=2.0)
    cache, ctrl = episode.RolloutCache(), GoalController()
    for w in (a, b):
        episode.run_episode(w, ctrl, seed=0, dyn=DYN, ev=EV, progress=False, cache=cache)
    assert cache.compiles == 2
    assert episode.env_fingerprint(episode.env_lib.Env.create(a, DYN)) != \
        episode.env_fingerprint(episode.env_lib.Env.create(b, DYN))


@pytest.mark.slow  # the batched and the sequential rollout of three maps: end to end
def test_batched_maps_equal_sequential_maps_including_early_stop():
    # Speed 3 m/s on a 15 m ring: drones arrive or collide well before the automatic episode length, and the two
    # maps stop in different chunks; the batched run must reproduce each map's sequential result and step count.
    kw = dict(n_agents=4, density=1.0, speed=3.0, maps=2, progress=False)
    a = episode.evaluate("goal", batch_maps=True, **kw)
    b = episode.evaluate("goal", batch_maps=False, **kw)
    assert all(r["batched"] for r in a["maps"]) and not any(r["batched"] for r in b["maps"])
    for ra, rb in zip(a["maps"], b["maps"]):
        assert ra["steps"] == rb["steps"]
        for k in ("sr", "cr", "mfct", "arrival", "speed"):
            np.testing.assert_allclose(ra[k], rb[k], rtol=1e-5, atol=1e-6)
    assert {r["steps"] for r in a["maps"]} != {int(episode.episode_steps(_world(0, n=4), DYN, EvalConfig()))}
    from panodp_mjx.provenance import versions
    assert a["config"]["versions"] == versions()  # results record jax / mujoco / mujoco-mjx / flax versions


def test_run_episodes_refuses_worlds_of_different_structure():
    import pytest
    with pytest.raises(ValueError, match="differ in static content"):
        episode.run_episodes([_world(0, density=0.5), _world(0, density=2.0)], GoalController(), [0, 1], dyn=DYN,
                             ev=EV, progress=False)
