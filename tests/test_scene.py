"""Scene layouts: circle swap, user obstacle files, XML export, training worlds."""

import math
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import layouts, mjcf_io, scene, train_worlds
from panodp_mjx.config import EvalConfig, SceneConfig
from panodp_mjx.errors import ConfigError, SceneError
from panodp_mjx.sim.world import info_from_model

# Generated coordinates are rounded to 6 significant digits (mjcf_io.quantize_for_xml): geometric identities hold
# to QUANT_TOL_M in metres for arenas of tens of metres.
QUANT_TOL_M = 1e-3
SMALL = SceneConfig(n_agents=16, min_ring_radius_m=8.0, density=1.0, seed=3)


def obstacle_arrays(world):
    g = world.info.obstacle_geom
    model = world.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data.geom_xpos[g].copy(), model.geom_size[g].copy()


def horizontal_clearance(points, radii, anchors):
    d = np.linalg.norm(points[:, None, :2] - anchors[None, :, :2], axis=-1).min(1)
    return d - radii


# --- circle swap ------------------------------------------------------------------------------------------------


def test_same_seed_same_map_different_seed_different_map():
    pos_a, size_a = obstacle_arrays(scene.circle_swap(SMALL))
    pos_b, size_b = obstacle_arrays(scene.circle_swap(SMALL))
    pos_c, _ = obstacle_arrays(scene.circle_swap(scene_cfg(seed=4)))
    np.testing.assert_array_equal(pos_a, pos_b)
    np.testing.assert_array_equal(size_a, size_b)
    assert pos_a.shape == pos_c.shape and not np.allclose(pos_a, pos_c)


def scene_cfg(**kw):
    return SceneConfig(**{**{f: getattr(SMALL, f) for f in ("n_agents", "min_ring_radius_m", "density", "seed")}, **kw})


@pytest.mark.parametrize("n", [16, 64, 200, 512])
def test_ring_geometry_goals_opposite_spacing_layers(n):
    cfg = SceneConfig(n_agents=n)
    start, goal, layer = scene.ring_layout(cfg)
    radius = scene.ring_radius(n, cfg)
    counts = scene.layer_counts(n, cfg)
    assert start.shape == (n, 3) and sum(counts) == n
    assert radius == pytest.approx(max(cfg.min_ring_radius_m, cfg.ring_radius_per_sqrt_agent_m * math.sqrt(n)))
    np.testing.assert_allclose(np.linalg.norm(start[:, :2], axis=1), radius)
    np.testing.assert_allclose(goal[:, :2], -start[:, :2], atol=1e-9)  # ring_layout is not quantized
    np.testing.assert_array_equal(goal[:, 2], start[:, 2])
    z = scene.layer_altitudes(len(counts), cfg)
    for l, n_l in enumerate(counts):
        assert np.sum(layer == l) == n_l
        np.testing.assert_allclose(start[layer == l, 2], z[l])
        assert 2 * math.pi * radius / n_l >= cfg.spacing_m - 1e-9
    # Fewest layers: one layer fewer would break the spacing.
    if len(counts) > 1:
        assert 2 * math.pi * radius / math.ceil(n / (len(counts) - 1)) < cfg.spacing_m
    np.testing.assert_allclose(np.diff(z), cfg.layer_gap_m)


def test_benchmark_sizes():
    assert [len(scene.layer_counts(n)) for n in (64, 128, 256, 512)] == [1, 2, 2, 3]
    assert 450 <= scene.obstacle_count(512) <= 550
    assert "| 512 |" in scene.benchmark_table()


@pytest.mark.parametrize("density", [0.5, 1.0, 2.0])
def test_density_count_and_clear_discs(density):
    cfg = scene_cfg(density=density)
    world = scene.circle_swap(cfg)
    pos, size = obstacle_arrays(world)
    n_expected = scene.obstacle_count(cfg.n_agents, cfg)
    assert n_expected == round(density * math.pi * scene.ring_radius(16, cfg) ** 2 / cfg.density_area_m2)
    assert len(pos) == n_expected
    anchors = np.concatenate([world.info.start_w, world.info.goal_w])
    assert np.all(horizontal_clearance(pos, size[:, 0], anchors) >= cfg.clear_radius_m - QUANT_TOL_M)
    assert np.all(np.linalg.norm(pos[:, :2], axis=1) <= scene.ring_radius(16, cfg) + QUANT_TOL_M)
    z_lo, z_hi = scene.obstacle_altitude_range(16, cfg)
    assert np.all((pos[:, 2] >= z_lo) & (pos[:, 2] <= z_hi))
    lo, hi = cfg.obstacle_radius_m
    assert np.all((size[:, 0] >= lo) & (size[:, 0] <= hi))


def test_zero_density_has_no_obstacles():
    assert len(scene.circle_swap(scene_cfg(density=0.0)).info.obstacle_geom) == 0


def test_yaw_rotates_starts_goals_obstacles_and_motion():
    yaw = 0.7
    base = scene.circle_swap(scene_cfg(dynamic_fraction=0.5))
    turned = scene.circle_swap(scene_cfg(dynamic_fraction=0.5, yaw_rad=yaw))
    rot = scene.yaw_matrix(yaw)
    tol = dict(atol=QUANT_TOL_M, rtol=0)
    np.testing.assert_allclose(turned.info.start_w, base.info.start_w @ rot.T, **tol)
    np.testing.assert_allclose(turned.info.goal_w, base.info.goal_w @ rot.T, **tol)
    np.testing.assert_allclose(obstacle_arrays(turned)[0], obstacle_arrays(base)[0] @ rot.T, **tol)
    np.testing.assert_allclose(turned.info.mocap_center, base.info.mocap_center @ rot.T, **tol)
    np.testing.assert_allclose(turned.info.mocap_motion[:, :3], base.info.mocap_motion[:, :3] @ rot.T, **tol)
    np.testing.assert_allclose(turned.info.mocap_motion[:, 3:], base.info.mocap_motion[:, 3:])


def test_dynamic_fraction_makes_moving_mocap_obstacles_on_the_same_map():
    static = scene.circle_swap(scene_cfg())
    moving = scene.circle_swap(scene_cfg(dynamic_fraction=0.25))
    n_obs = len(static.info.obstacle_geom)
    n_dyn = round(0.25 * n_obs)
    assert static.model.nmocap == 0 and moving.model.nmocap == n_dyn
    assert np.sum(moving.info.obstacle_mocap >= 0) == n_dyn
    motion = moving.info.mocap_motion
    assert motion.shape == (n_dyn, 5)
    assert np.all(motion[:, 3] >= scene.DYNAMIC_FREQ_HZ[0]) and np.any(np.linalg.norm(motion[:, :2], axis=1) > 0)
    # The same spheres (sorted by position), only some of them move.
    key = lambda p: p[np.lexsort(p.T)]
    np.testing.assert_allclose(key(obstacle_arrays(static)[0]), key(obstacle_arrays(moving)[0]))
    # Even at full horizontal excursion a moving sphere stays out of the clear discs.
    anchors = np.concatenate([moving.info.start_w, moving.info.goal_w])
    radius = moving.model.geom_size[moving.info.obstacle_geom[moving.info.obstacle_mocap >= 0], 0]
    excursion = np.linalg.norm(motion[:, :2], axis=1)
    clear = horizontal_clearance(moving.info.mocap_center, radius + excursion, anchors)
    assert np.all(clear >= SMALL.clear_radius_m - QUANT_TOL_M)


def test_xml_round_trip(tmp_path):
    world = scene.circle_swap(scene_cfg(dynamic_fraction=0.2))
    path = mjcf_io.write_scene(world, tmp_path / "swap.xml")
    model = mujoco.MjModel.from_xml_path(path)
    info = info_from_model(model)
    assert info.n_drones == 16
    assert [model.body(int(b)).name for b in info.drone_body] == [f"drone_{i}" for i in range(16)]
    np.testing.assert_array_equal(info.start_w, world.info.start_w)  # bit-identical (quantize_for_xml)
    np.testing.assert_array_equal(info.goal_w, world.info.goal_w)
    np.testing.assert_array_equal(info.obstacle_geom, world.info.obstacle_geom)
    np.testing.assert_array_equal(info.obstacle_mocap, world.info.obstacle_mocap)
    for field in ("geom_pos", "geom_size", "geom_quat", "body_pos", "body_quat"):
        np.testing.assert_array_equal(getattr(model, field), getattr(world.model, field), err_msg=field)


def test_episode_length():
    assert scene.episode_length_s(20.0, EvalConfig(time_factor=1.5)) == pytest.approx(1.5 * 40.0 / 0.75)
    assert scene.episode_length_s(20.0, EvalConfig(speed_mps=2.0, time_factor=1.5)) == pytest.approx(30.0)
    assert scene.episode_length_s(500.0) == EvalConfig().max_episode_s
    assert scene.episode_length_s(20.0, EvalConfig(episode_s=7.0)) == 7.0


# --- user obstacles ---------------------------------------------------------------------------------------------

USER_XML = """
<mujoco>
  <worldbody>
    <geom name="ground" type="plane" size="10 10 0.1"/>
    <geom name="ball" type="sphere" size="0.5" pos="1 0 2"/>
    <geom name="pill" type="capsule" fromto="-1 -1 1  -1 -1 3" size="0.3"/>
    <body name="shelf" pos="0 2 2" euler="0 0 90">
      <geom name="crate" type="box" size="0.4 0.2 0.3" pos="1 0 0"/>
      <geom type="ellipsoid" size="0.3 0.4 0.5"/>
    </body>
    <body name="mover" pos="2 2 2" mocap="true">
      <geom name="moving_ball" type="sphere" size="0.4"/>
    </body>
  </worldbody>
</mujoco>
"""


def write(tmp_path, text, name="obstacles.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_load_user_obstacles_global_poses(tmp_path):
    obs = mjcf_io.load_obstacles_xml(write(tmp_path, USER_XML))
    by_name = {o.name: o for o in obs}
    assert sorted(by_name) == ["user_ball", "user_crate", "user_geom4", "user_moving_ball", "user_pill"]
    assert by_name["user_ball"].type == "sphere" and by_name["user_ball"].size == (0.5,)
    pill = by_name["user_pill"]
    assert pill.type == "capsule"
    np.testing.assert_allclose(pill.pos, (-1, -1, 2), atol=1e-9)
    np.testing.assert_allclose(pill.size, (0.3, 1.0))
    crate = by_name["user_crate"]  # body turned 90 deg about z: its local +x offset points along world +y
    np.testing.assert_allclose(crate.pos, (0, 3, 2), atol=1e-9)
    np.testing.assert_allclose(np.abs(crate.quat), (math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)), atol=1e-9)
    assert by_name["user_geom4"].type == "ellipsoid" and by_name["user_geom4"].size == (0.3, 0.4, 0.5)
    assert by_name["user_moving_ball"].mocap and not by_name["user_ball"].mocap


def test_user_obstacles_merged_into_circle_swap(tmp_path):
    path = write(tmp_path, USER_XML)
    plain = scene.circle_swap(scene_cfg(density=0.0))
    merged = scene.circle_swap(scene_cfg(density=0.0, yaw_rad=0.5), obstacles_xml=path)
    assert len(merged.info.obstacle_geom) == len(plain.info.obstacle_geom) + 5
    assert merged.model.nmocap == 1
    gid = mujoco.mj_name2id(merged.model, mujoco.mjtObj.mjOBJ_GEOM, "user_ball")
    np.testing.assert_allclose(merged.model.geom_pos[gid], scene.rotate_points(np.array([1.0, 0, 2]), 0.5),
                               atol=QUANT_TOL_M)
    assert merged.model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_SPHERE


@pytest.mark.parametrize("text,pattern", [
    ("<mujoco><worldbody><geom size='1'", r"bad\.xml: invalid MJCF"),
    ("<mujoco><worldbody><geom name='pole' type='cylinder' size='0.2 1'/></worldbody></mujoco>",
     r"bad\.xml: <geom name='pole'> \(geom index 0\) has type='cylinder'; allowed types: box, capsule, ellipsoid, "
     r"sphere"),
    ("<mujoco><worldbody><body name='door'><joint name='hinge' type='hinge'/><geom size='0.1'/></body>"
     "</worldbody></mujoco>", r"bad\.xml: <body name='door'> has <joint name='hinge'> \(type hinge\).*static"),
    ("<mujoco><worldbody><body name='ball'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>",
     r"bad\.xml: <body name='ball'>.*\(type free\)"),
])
def test_bad_user_files_are_refused_with_file_and_element(tmp_path, text, pattern):
    with pytest.raises(SceneError, match=pattern):
        mjcf_io.load_obstacles_xml(write(tmp_path, text, "bad.xml"))


def test_missing_user_file_is_refused(tmp_path):
    with pytest.raises(SceneError, match=r"nowhere\.xml: cannot read"):
        scene.circle_swap(SMALL, obstacles_xml=tmp_path / "nowhere.xml")


def test_user_obstacle_on_a_start_is_refused(tmp_path):
    start = scene.ring_layout(SMALL)[0][3]
    text = (f"<mujoco><worldbody><geom name='rock' type='box' size='0.3 0.3 0.3' "
            f"pos='{start[0] + 0.5} {start[1]} {start[2]}'/></worldbody></mujoco>")
    with pytest.raises(SceneError, match=r"rocks\.xml: obstacle 'user_rock' \(box .*overlaps drone 3's start"):
        scene.circle_swap(SMALL, obstacles_xml=write(tmp_path, text, "rocks.xml"))


@pytest.mark.parametrize("kw,pattern", [
    (dict(n_agents=0), "SceneConfig.n_agents"),
    (dict(density=-1.0), "SceneConfig.density"),
    (dict(dynamic_fraction=1.5), "SceneConfig.dynamic_fraction"),
])
def test_bad_config_is_refused_by_field(kw, pattern):
    with pytest.raises(ConfigError, match=pattern):
        scene.circle_swap(SceneConfig(**kw))


def test_overlapping_starts_are_refused():
    # One layer of 64 drones 0.32 m apart: above spacing_m, below 2 * drone_radius_m + START_MARGIN_M = 0.4 m.
    cfg = SceneConfig(n_agents=64, spacing_m=0.31, min_ring_radius_m=1.0, ring_radius_per_sqrt_agent_m=0.4075,
                      density=0.0)
    assert scene.layer_counts(64, cfg) == [64]
    with pytest.raises(SceneError, match=r"SceneConfig.spacing_m.*starts are 0\.3\d\d m apart, need >= .*0\.400"):
        scene.circle_swap(cfg)


def test_make_scene_dispatches_by_layout():
    world = layouts.make_scene(scene_cfg())
    assert world.info.n_drones == 16
    with pytest.raises(SceneError, match=r"SceneConfig.layout: no scene builder for 'train'.*train_template"):
        layouts.make_scene(SceneConfig(layout="train"))


def test_impossible_density_is_refused():
    with pytest.raises(SceneError, match="SceneConfig.density: could place only"):
        scene.circle_swap(scene_cfg(clear_radius_m=30.0))


# --- training worlds --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("g", [4, 5, 8])
def test_swap_patterns_are_separated_and_cross_the_field(g):
    n, half_d, gap = 8, 6.0, 1.0
    rank = jnp.argsort(jnp.argsort(jnp.where(jnp.arange(n) < g, jax.random.uniform(jax.random.key(1), (n,)), 9.0)))
    starts, goals = map(np.asarray, train_worlds.swap_patterns_xy(jnp.arange(n), jnp.int32(g), half_d, gap, rank))
    assert starts.shape == goals.shape == (train_worlds.N_SWAP_PATTERNS, n, 2)
    for p in range(train_worlds.N_SWAP_PATTERNS):
        for pts in (starts[p, :g], goals[p, :g]):
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(g) * 1e9
            assert d.min() >= gap - 1e-5, train_worlds.SWAP_PATTERNS[p]
        travel = np.linalg.norm(goals[p, :g] - starts[p, :g], axis=-1)
        assert travel.min() >= 2 * half_d - 1e-5, train_worlds.SWAP_PATTERNS[p]  # every drone crosses the field


@pytest.fixture(scope="module")
def template():
    return train_worlds.train_template(n_drones=8, max_obstacles=16)


def test_sample_train_worlds_shapes_ranges_and_parking(template):
    cfg = SceneConfig()
    sample = jax.jit(lambda k: train_worlds.sample_train_worlds(k, template.info, 32, cfg))
    tw = sample(jax.random.key(0))
    assert tw.body_pos.shape == tw.goal_w.shape == (32, 8, 3)
    assert tw.obstacle_pos.shape == (32, 16, 3) and tw.obstacle_radius.shape == (32, 16)
    assert tw.active.shape == (32, 8) and tw.active.dtype == jnp.bool_ and tw.yaw.shape == (32,)
    n_active = np.asarray(tw.active.sum(1))
    assert n_active.min() >= 4 and n_active.max() <= 8 and len(set(n_active)) > 1
    assert np.all(np.abs(tw.yaw) <= cfg.train_yaw_max_rad)
    assert np.all((tw.max_speed >= 0.75) & (tw.max_speed <= 3.25))
    assert len(set(np.asarray(tw.pattern))) > 3
    active, obs_on = np.asarray(tw.active), np.asarray(tw.obstacle_active)
    body, goal, obs = map(np.asarray, (tw.body_pos, tw.goal_w, tw.obstacle_pos))
    assert np.all(body[~active, 2] == train_worlds.PARK_DRONE_Z_M)
    assert np.all(obs[~obs_on, 2] == train_worlds.PARK_OBSTACLE_Z_M)
    lo, hi = cfg.train_altitude_m
    assert np.all((body[active, 2] >= lo) & (body[active, 2] <= hi))
    for w in range(32):  # clear discs around active starts and goals
        anchors = np.concatenate([body[w, active[w]], goal[w, active[w]]])
        clear = horizontal_clearance(obs[w, obs_on[w]], np.asarray(tw.obstacle_radius[w, obs_on[w]]), anchors)
        assert np.all(clear >= cfg.train_clear_radius_m - 1e-5)
    same = sample(jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(same.obstacle_pos), obs)


@pytest.mark.slow  # compiles a vmapped mjx.step of the training template: end to end
def test_apply_train_world_batches_into_mjx_step(template):
    mx = mjx.put_model(template.model)
    info = template.info
    tw = train_worlds.sample_train_worlds(jax.random.key(1), info, 2)
    mx_b = jax.vmap(train_worlds.apply_train_world, in_axes=(None, None, 0))(mx, info, tw)
    assert mx_b.body_pos.shape == (2,) + mx.body_pos.shape
    d_b = jax.vmap(lambda _: mjx.make_data(mx))(jnp.arange(2))
    d_b = jax.jit(jax.vmap(mjx.step))(mx_b, d_b)
    assert d_b.qpos.shape == (2, mx.nq)
    np.testing.assert_allclose(d_b.geom_xpos[:, info.obstacle_geom], tw.obstacle_pos, atol=1e-5)
    np.testing.assert_allclose(d_b.xpos[:, info.drone_body], tw.body_pos, atol=0.01)  # one step of free fall
    np.testing.assert_allclose(mx_b.geom_size[:, info.obstacle_geom, 0], tw.obstacle_radius)


def test_the_example_obstacles_file_loads():
    """assets/example_obstacles.xml, used by docs/SCENES.md's command, is valid MJCF (no '--' inside comments)."""
    from panodp_mjx.sim import mjcf_io
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets", "example_obstacles.xml")
    obs = mjcf_io.load_obstacles_xml(path)
    assert len(obs) >= 5 and {o.type for o in obs} >= {"capsule", "box"}
