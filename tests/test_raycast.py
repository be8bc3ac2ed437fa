"""raycast.cast / sense_depth against MuJoCo's float64 mj_ray on random scenes (CPU, small sizes)."""

from __future__ import annotations

import copy
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import raycast
from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import SensorConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import GROUP_VISUAL, Obstacle, build_world, info_from_model

TOL_M = 1e-4  # agreement with mj_ray (m)
FP_TOL_M = 1e-5  # float32 rounding between two compilations of the same computation (m)
D_MAX = 24.0
SMALL_SENSOR = SensorConfig(width=16, height=12, fov_deg=100.0, cull_tile_px=8, candidate_block=2)  # 2×2 tiles/cam
TEST_BLOCK = 2  # candidates per scan step in tests (small: the block is unrolled, compile time grows with it)
TYPES = ("sphere", "capsule", "ellipsoid", "box")


def random_quat(rng) -> tuple:
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


def random_rotation(rng, n: int) -> np.ndarray:
    """(n, 3, 3) uniformly random rotations."""
    out = np.zeros((n, 9))
    for i in range(n):
        mujoco.mju_quat2Mat(out[i], np.asarray(random_quat(rng)))
    return out.reshape(n, 3, 3)


def random_obstacles(rng, n: int, half_extent: float = 7.0, n_mocap: int = 1) -> list:
    obs = []
    for j in range(n):
        t = TYPES[j % len(TYPES)]
        size = {"sphere": (rng.uniform(0.3, 1.2),),
                "capsule": (rng.uniform(0.2, 0.6), rng.uniform(0.2, 1.5)),
                "ellipsoid": tuple(rng.uniform(0.2, 1.2, 3)),
                "box": tuple(rng.uniform(0.2, 1.2, 3))}[t]
        pos = tuple(rng.uniform([-half_extent, -half_extent, 0.3], [half_extent, half_extent, 4.0]))
        obs.append(Obstacle(t, pos, size, quat=random_quat(rng), mocap=j < n_mocap))
    return obs


def make_scene(seed: int, n_drones: int = 4, n_obs: int = 24, **world_kw):
    """Random world; drones displaced by qpos and the mocap obstacle moved, kinematics run in C and MJX."""
    rng = np.random.default_rng(seed)
    start = rng.uniform([-5, -5, 1.0], [5, 5, 3.0], (n_drones, 3))
    world = build_world(start, start, random_obstacles(rng, n_obs), **world_kw)
    m = world.model
    qpos = np.zeros(m.nq)
    qpos[world.info.qpos_adr.ravel()] = rng.uniform(-0.5, 0.5, n_drones * 3)
    mocap_bodies = np.nonzero(m.body_mocapid >= 0)[0]
    mocap_pos = np.zeros((m.nmocap, 3))
    mocap_pos[m.body_mocapid[mocap_bodies]] = m.body_pos[mocap_bodies] + rng.uniform(-1.0, 1.0, (m.nmocap, 3))
    data = mujoco.MjData(m)
    data.qpos[:] = qpos
    data.mocap_pos[:] = mocap_pos
    mujoco.mj_kinematics(m, data)
    mx = mjx.put_model(m)
    d = mjx.make_data(mx).replace(qpos=jnp.asarray(qpos, jnp.float32), mocap_pos=jnp.asarray(mocap_pos, jnp.float32))
    d = mjx.kinematics(mx, d)
    return world, data, mx, d


def drone_origins(world, data) -> np.ndarray:
    return np.asarray(data.geom_xpos[world.info.drone_geom], np.float32)


def random_dirs(rng, shape) -> np.ndarray:
    v = rng.normal(size=tuple(shape) + (3,))
    return (v / np.linalg.norm(v, axis=-1, keepdims=True)).astype(np.float32)


def mj_ray_depth(m, data, origins, dirs, bodies, geomgroup, d_max, clamp: bool = True) -> np.ndarray:
    """Reference (N, ...) distances from mujoco.mj_ray with bodyexclude = bodies[n]; no hit: inf, clamped to d_max."""
    flat = dirs.reshape(dirs.shape[0], -1, 3)
    out = np.full(flat.shape[:2], np.inf)
    gg = np.asarray(geomgroup, np.uint8)
    gid = np.zeros(1, np.int32)
    for n in range(flat.shape[0]):
        o = np.asarray(origins[n], np.float64)
        for r in range(flat.shape[1]):
            x = mujoco.mj_ray(m, data, o, np.asarray(flat[n, r], np.float64), gg, 1, int(bodies[n]), gid)
            out[n, r] = np.inf if x < 0 else x
    if clamp:
        out = np.minimum(out, d_max)
    return out.reshape(dirs.shape[:-1])


def jit_cast(geoms, d_max=D_MAX, k=1000, chunk=0, cand_block=TEST_BLOCK):
    return jax.jit(lambda mx, d, o, v: raycast.cast(geoms, mx, d, o, v, d_max, k, chunk, cand_block=cand_block))


@pytest.mark.parametrize("seed", [0, 1])
def test_sense_depth_matches_mj_ray(seed):
    """Cameras of randomly oriented drones vs mj_ray: obstacles of all types, floor, peers, a moved mocap body."""
    sensor = SMALL_SENSOR
    world, data, mx, d = make_scene(seed)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
    origin = drone_origins(world, data)
    R_wb = random_rotation(np.random.default_rng(100 + seed), origin.shape[0]).astype(np.float32)
    depth = np.asarray(jax.jit(lambda mx, d, o, R: raycast.sense_depth(geoms, mx, d, o, R, sensor))(
        mx, d, origin, R_wb))
    assert depth.shape == (origin.shape[0], sensor.n_cams, sensor.height, sensor.width)
    dirs_w = np.einsum("nij,chwj->nchwi", R_wb, camera_dirs_b(sensor))
    ref = mj_ray_depth(world.model, data, origin, dirs_w, world.info.drone_body, sensor.geomgroup, D_MAX)
    np.testing.assert_allclose(depth, ref, atol=TOL_M, rtol=0)
    assert (ref < D_MAX).mean() > 0.3, "scene too empty to test anything"


def test_tiles_round_trip():
    sensor = SMALL_SENSOR
    assert sensor.cull_tile_hw == (6, 8)
    tiled = raycast.tiled_camera_dirs_b(sensor)
    assert tiled.shape == (sensor.n_cams * 4, 48, 3)
    for axis in range(3):
        img = np.asarray(raycast.untile_depth(jnp.asarray(tiled[None, :, :, axis]), sensor))[0]
        np.testing.assert_array_equal(img, camera_dirs_b(sensor)[..., axis])


@pytest.mark.parametrize("seed", [3])
def test_random_rays_misses_and_range(seed):
    """Random directions with a short range: misses read d_max and hits beyond d_max read d_max."""
    d_max = 5.0
    world, data, mx, d = make_scene(seed, n_drones=3, floor_size=6.0)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    origin = drone_origins(world, data)
    dirs = random_dirs(np.random.default_rng(seed), (origin.shape[0], 400))
    got = np.asarray(jit_cast(geoms, d_max)(mx, d, origin, dirs))
    raw = mj_ray_depth(world.model, data, origin, dirs, world.info.drone_body, (1, 1, 0, 0, 0, 0), d_max,
                       clamp=False)
    assert np.isinf(raw).any() and (np.isfinite(raw) & (raw > d_max)).any() and (raw < d_max).any()
    np.testing.assert_allclose(got, np.minimum(raw, d_max), atol=TOL_M, rtol=0)
    assert np.all(got[raw >= d_max] == d_max)


def test_self_exclusion_sees_peers_not_self():
    """Drone 0 (inside its own proxy) sees drone 1's proxy surface; rays elsewhere in empty space read d_max."""
    r = 0.15
    start = np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 2.0]])
    world = build_world(start, start, (), floor=False, drone_radius=r)
    mx = mjx.put_model(world.model)
    d = mjx.kinematics(mx, mjx.make_data(mx))
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    dirs = np.array([[[1, 0, 0], [0, 1, 0], [0, 0, -1], [-1, 0, 0]],
                     [[-1, 0, 0], [1, 0, 0], [0, 0, 1], [0, -1, 0]]], np.float32)
    got = np.asarray(jit_cast(geoms)(mx, d, start.astype(np.float32), dirs))
    expected = np.array([[3.0 - r, D_MAX, D_MAX, D_MAX], [3.0 - r, D_MAX, D_MAX, D_MAX]])
    np.testing.assert_allclose(got, expected, atol=TOL_M)
    # The same origins cast as "drone 1" for both rows: row 0 now sees its own proxy from inside (exit at r).
    as_drone_1 = jax.jit(lambda mx, d: raycast.cast(geoms, mx, d, start, dirs, D_MAX, 8, self_index=jnp.ones(2, int),
                                                           cand_block=TEST_BLOCK))
    got_other = as_drone_1(mx, d)
    np.testing.assert_allclose(np.asarray(got_other)[0], [r, r, r, r], atol=TOL_M)


def test_geoms_on_drone_body_are_excluded_and_groups_filter():
    """A sensed extra geom on drone 0's body is drone 0's own; geomgroup flags select obstacles / drones."""
    world, _, _, _ = make_scene(5, n_drones=3, n_obs=12)
    spec = world.spec
    spec.body("drone_0").add_geom(name="drone_0_arm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.05, 0.02],
                                  pos=[0.2, 0, 0], group=1, contype=0, conaffinity=0)
    m = spec.compile()
    info = info_from_model(m)
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    mx = mjx.put_model(m)
    d = mjx.kinematics(mx, mjx.make_data(mx))
    arm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "drone_0_arm")
    origin = drone_origins(world, data)
    dirs = random_dirs(np.random.default_rng(5), (3, 300))
    dirs[1:, 0] = data.geom_xpos[arm] - origin[1:]  # peers look straight at the arm
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    for flags in [(1, 0, 0, 0, 0, 0), (0, 1, 0, 0, 0, 0)]:
        geoms = raycast.SensedGeoms.from_model(m, info, SensorConfig(geomgroup=flags))
        assert geoms.geom_owner[arm] == 0
        got = np.asarray(jit_cast(geoms)(mx, d, origin, dirs))
        ref = mj_ray_depth(m, data, origin, dirs, info.drone_body, flags, D_MAX)
        np.testing.assert_allclose(got, ref, atol=TOL_M, rtol=0)
        if flags[1]:
            assert np.all(got[1:, 0] < D_MAX), "peers must see drone 0's arm"
        else:
            assert geoms.group(raycast.SPHERE) is None or geoms.group(raycast.SPHERE).owner.max() < 0


def test_culling_exact_when_k_covers_groups_and_chunking_identical():
    world, data, mx, d = make_scene(6, n_drones=5, n_obs=28)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    k_all = max(g.size for g in geoms.groups)
    origin = drone_origins(world, data)
    dirs = random_dirs(np.random.default_rng(6), (5, 2, 150))  # two bundles per drone
    exact = np.asarray(jit_cast(geoms, k=k_all)(mx, d, origin, dirs))
    ref = mj_ray_depth(world.model, data, origin, dirs, world.info.drone_body, (1, 1, 0, 0, 0, 0), D_MAX)
    np.testing.assert_allclose(exact, ref, atol=TOL_M, rtol=0)
    chunked = np.asarray(jit_cast(geoms, k=k_all, chunk=2, cand_block=3)(mx, d, origin, dirs))
    np.testing.assert_allclose(chunked, exact, atol=FP_TOL_M, rtol=0)  # same math, other fusion: rounding only
    # Few candidates: geoms can only disappear (never nearer than exact), and some do.
    culled = np.asarray(jit_cast(geoms, k=1)(mx, d, origin, dirs))
    assert np.all(culled >= exact - TOL_M) and np.any(culled > exact + TOL_M)


def two_sized_worlds(world, data, mx, d, factor: float):
    """Two worlds of one model, the second with every obstacle `factor` times larger: the batched model and data
    (vmap axes) and, per world, its host model and data with kinematics run (the mj_ray reference)."""
    m = world.model
    scale = np.ones((2, m.ngeom, 1))
    scale[1, world.info.obstacle_geom] = factor
    sizes = m.geom_size[None] * scale
    mx_b = mx.replace(geom_size=jnp.asarray(sizes, jnp.float32))
    axes = jax.tree.map(lambda _: None, mx).replace(geom_size=0)
    d_b = jax.tree.map(lambda a: jnp.stack([a, a]), d)
    hosts = []
    for w in range(2):
        m_w = copy.deepcopy(m)
        m_w.geom_size[:] = sizes[w]
        m_w.geom_rbound[world.info.obstacle_geom] *= scale[w, world.info.obstacle_geom, 0]
        data_w = mujoco.MjData(m_w)
        data_w.qpos[:], data_w.mocap_pos[:] = data.qpos, data.mocap_pos
        mujoco.mj_kinematics(m_w, data_w)
        hosts.append((m_w, data_w))
    return mx_b, axes, d_b, hosts


def test_vmap_over_worlds_with_different_obstacle_sizes():
    world, data, mx, d = make_scene(7, n_drones=3, n_obs=16)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    mx_b, axes, d_b, hosts = two_sized_worlds(world, data, mx, d, 1.6)
    origin = drone_origins(world, data)
    dirs = random_dirs(np.random.default_rng(7), (3, 200))
    fn = jax.vmap(lambda mx_w, d_w: raycast.cast(geoms, mx_w, d_w, origin, dirs, D_MAX, 8, cand_block=TEST_BLOCK), in_axes=(axes, 0))
    got = np.asarray(jax.jit(fn)(mx_b, d_b))
    assert not np.allclose(got[0], got[1])
    for w, (m_w, data_w) in enumerate(hosts):
        ref = mj_ray_depth(m_w, data_w, origin, dirs, world.info.drone_body, (1, 1, 0, 0, 0, 0), D_MAX)
        np.testing.assert_allclose(got[w], ref, atol=TOL_M, rtol=0)


def test_dense_reference_agrees():
    world, data, mx, d = make_scene(8, n_drones=3, n_obs=12)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    origin = drone_origins(world, data)
    dirs = random_dirs(np.random.default_rng(8), (3, 100))
    dense = jax.jit(lambda mx, d: raycast.cast_dense_mjx(mx, d, origin, dirs, D_MAX, geoms.geomgroup,
                                                         geoms.geom_owner))(mx, d)
    ours = jit_cast(geoms)(mx, d, origin, dirs)
    np.testing.assert_allclose(np.asarray(dense), np.asarray(ours), atol=TOL_M, rtol=0)


def test_unsupported_sensed_type_is_refused_by_name():
    world, _, _, _ = make_scene(9, n_drones=1, n_obs=2)
    spec = world.spec
    spec.worldbody.add_geom(name="pillar", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.3, 2.0, 0], pos=[4, 4, 2])
    spec.worldbody.add_geom(name="decor", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.3, 2.0, 0], pos=[-4, 4, 2],
                            group=GROUP_VISUAL)
    m = spec.compile()
    with pytest.raises(SceneError, match="'pillar'.*CYLINDER"):
        raycast.SensedGeoms.from_model(m, info_from_model(m), SensorConfig())
    spec.delete(spec.geom("pillar"))
    m = spec.compile()
    raycast.SensedGeoms.from_model(m, info_from_model(m), SensorConfig())  # unsensed cylinder is fine


def test_no_gradient_and_hashable():
    world, data, mx, d = make_scene(10, n_drones=2, n_obs=8)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig())
    assert hash(geoms) == hash(raycast.SensedGeoms.from_model(world.model, world.info, SensorConfig()))
    origin = jnp.asarray(drone_origins(world, data))
    dirs = jnp.asarray(random_dirs(np.random.default_rng(10), (2, 50)))
    g = jax.jit(jax.grad(lambda o: raycast.cast(geoms, mx, d, o, dirs, D_MAX, 4, cand_block=TEST_BLOCK).sum()))(origin)
    assert np.all(np.asarray(g) == 0)
