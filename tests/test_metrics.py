"""Tests of clearance geometry and episode metrics (panodp_mjx.sim.metrics) on hand-built scenes and trajectories."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from panodp_mjx.sim import metrics
from panodp_mjx.sim.world import Obstacle, build_world


def _quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (float(np.cos(angle / 2)), *(np.sin(angle / 2) * axis).tolist())


def _scene(obstacles, start=((0.0, 0.0, 2.0),), goal=None, floor=True):
    start = np.asarray(start, float)
    goal = start + 1.0 if goal is None else np.asarray(goal, float)
    world = build_world(start, goal, obstacles=obstacles, floor=floor)
    mx = mjx.put_model(world.model)
    data = mujoco.MjData(world.model)
    mujoco.mj_kinematics(world.model, data)  # = mjx.kinematics (checked in the mocap test), without its compile
    d = mjx.put_data(world.model, data)
    return world, mx, d, metrics.ObstacleGeoms.create(world.model, world.info)


# Jitted entry points: one compile per call signature is much cheaper on the CPU than eager op-by-op dispatch.
_obstacle_distance = jax.jit(metrics.obstacle_distance, static_argnames="chunk")
_drone_distances = jax.jit(metrics.drone_distances, static_argnames="chunk")
_clearance = jax.jit(metrics.clearance, static_argnames="chunk")


def _fibonacci(n):
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5 ** 0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=-1)


def _surface_local(ob: Obstacle, n=60_000):
    """Dense surface samples of an obstacle in its local frame (NumPy, float64)."""
    s = np.asarray(ob.size, float)
    if ob.type == "sphere":
        return _fibonacci(n) * s[0]
    if ob.type == "ellipsoid":
        return _fibonacci(4 * n) * s
    if ob.type == "capsule":
        r, h = s[0], s[1]
        u = _fibonacci(n) * r
        caps = u + np.where(u[:, 2:] >= 0, [0, 0, h], [0, 0, -h])
        th, z = np.meshgrid(np.linspace(0, 2 * np.pi, 400), np.linspace(-h, h, 200))
        side = np.stack([r * np.cos(th).ravel(), r * np.sin(th).ravel(), z.ravel()], axis=-1)
        return np.concatenate([caps, side])
    if ob.type == "box":
        faces = []
        g = np.linspace(-1, 1, 161)
        a, b = [x.ravel() for x in np.meshgrid(g, g)]
        for ax in range(3):
            o = [k for k in range(3) if k != ax]
            for sign in (-1, 1):
                p = np.zeros((a.size, 3))
                p[:, ax] = sign * s[ax]
                p[:, o[0]] = a * s[o[0]]
                p[:, o[1]] = b * s[o[1]]
                faces.append(p)
        return np.concatenate(faces)
    raise ValueError(ob.type)


def _inside_local(ob: Obstacle, q):
    s = np.asarray(ob.size, float)
    if ob.type == "sphere":
        return np.linalg.norm(q, axis=-1) < s[0]
    if ob.type == "ellipsoid":
        return np.linalg.norm(q / s, axis=-1) < 1
    if ob.type == "capsule":
        z = np.clip(q[:, 2], -s[1], s[1])
        return np.linalg.norm(q - np.stack([0 * z, 0 * z, z], -1), axis=-1) < s[0]
    return np.all(np.abs(q) < s, axis=-1)


def _brute_force(ob: Obstacle, points_w):
    """Signed distance from world points to the sampled surface (upper bound on |distance|)."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(ob.quat, float))
    rot = rot.reshape(3, 3)
    surf = _surface_local(ob) @ rot.T + np.asarray(ob.pos)
    q = (points_w - np.asarray(ob.pos)) @ rot
    dist = np.array([np.min(np.linalg.norm(surf - p, axis=-1)) for p in points_w])
    return np.where(_inside_local(ob, q), -dist, dist)


ROTATED = [
    Obstacle("sphere", (0.0, 0.0, 3.0), (0.8,)),
    Obstacle("capsule", (20.0, 0.0, 3.0), (0.4, 1.1), quat=_quat((1, 2, 0.5), 0.9)),
    Obstacle("ellipsoid", (0.0, 20.0, 3.0), (1.2, 0.5, 0.3), quat=_quat((0.3, -1, 2), 1.3)),
    Obstacle("box", (20.0, 20.0, 3.0), (0.9, 0.4, 0.25), quat=_quat((-1, 0.4, 1), 2.1)),
    Obstacle("ellipsoid", (-20.0, 0.0, 3.0), (3.0, 1.0, 0.2), quat=_quat((0, 0, 1), 0.4)),
]


def test_signed_distances_match_brute_force_on_rotated_geoms():
    world, mx, d, og = _scene(ROTATED)
    assert og.n == len(ROTATED) and og.has_floor
    rng = np.random.default_rng(0)
    cols = []
    for ob in ROTATED:  # points in 1.5 x the local bounding box + 0.3 m, rotated into the world
        s = np.asarray(ob.size, float)
        half = {"sphere": lambda: s[[0, 0, 0]], "capsule": lambda: np.array([s[0], s[0], s[0] + s[1]])}.get(
            ob.type, lambda: s)()
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(ob.quat, float))
        box = rng.uniform(-1.0, 1.0, (30, 3)) * (1.5 * half + 0.3)
        surf = _surface_local(ob, 2000)
        radial = surf[rng.integers(0, len(surf), 30)] * rng.uniform(0.3, 1.6, (30, 1))  # ~half inside
        local = np.concatenate([box, radial])
        cols.append(np.asarray(ob.pos) + local @ rot.reshape(3, 3).T)
    pts = np.concatenate(cols).astype(np.float32)
    dist = np.asarray(jax.jit(metrics.geom_distances)(og, mx, d, pts))
    assert dist.shape == (pts.shape[0], len(ROTATED))
    for j, ob in enumerate(ROTATED):
        p = pts[60 * j:60 * (j + 1)].astype(np.float64)
        bf = _brute_force(ob, p)
        ours = dist[60 * j:60 * (j + 1), j]
        assert (bf < 0).any() and (bf > 0).any(), ob.type
        assert np.all(np.sign(ours) == np.sign(bf)), ob.type
        if ob.type == "ellipsoid":
            out = bf > 0
            # Conservative outside: never above the true distance (bf is an upper bound, within sampling).
            np.testing.assert_allclose(ours[out], bf[out], atol=1.5e-2, err_msg=ob.type)
            assert np.all(ours[out] <= bf[out] + 1e-4)
            # Inside: an under-estimate of the depth.
            assert np.all((ours[~out] <= 0) & (ours[~out] >= bf[~out] - 1e-4))
        else:
            np.testing.assert_allclose(ours, bf, atol=1e-2, err_msg=ob.type)
    # The nearest-obstacle distance is the row minimum; chunking does not change it.
    near = np.asarray(_obstacle_distance(og, mx, d, pts))
    np.testing.assert_allclose(near, dist.min(axis=1), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(_obstacle_distance(og, mx, d, pts, chunk=64)), near, atol=1e-6)


def test_known_distances():
    obs = [
        Obstacle("sphere", (2.0, 0.0, 1.0), (0.5,)),
        Obstacle("box", (0.0, 10.0, 1.0), (0.5, 0.3, 0.2), quat=_quat((0, 0, 1), np.pi / 2)),
        Obstacle("capsule", (10.0, 0.0, 1.0), (0.2, 1.0), quat=_quat((1, 0, 0), np.pi / 2)),  # axis along y
        Obstacle("ellipsoid", (10.0, 10.0, 1.0), (1.5, 0.5, 0.25)),
    ]
    _, mx, d, og = _scene(obs)
    pts = np.array([
        [0.0, 0.0, 1.0],  # sphere: 1.5
        [2.0, 0.0, 1.2],  # inside sphere: -0.3
        [0.0, 11.0, 1.0],  # box rotated 90 deg: local x along world y -> 1 - 0.5 = 0.5
        [0.0, 10.0, 1.1],  # inside box: nearest face z: -0.1
        [10.0, 1.5, 1.0],  # capsule end cap along y: 1.5 - 1 - 0.2 = 0.3
        [10.5, 0.3, 1.0],  # capsule side: 0.5 - 0.2 = 0.3
        [12.5, 10.0, 1.0],  # ellipsoid major axis: 1.0
        [10.0, 10.0, 2.25],  # ellipsoid minor axis: 1.0
        [10.0, 12.0, 1.0],  # ellipsoid middle axis: 1.5
    ], np.float32)
    dist = np.asarray(jax.jit(metrics.geom_distances)(og, mx, d, pts))
    want = {(0, 0): 1.5, (1, 0): -0.3, (2, 1): 0.5, (3, 1): -0.1, (4, 2): 0.3, (5, 2): 0.3, (6, 3): 1.0,
            (7, 3): 1.0, (8, 3): 1.5}
    for (i, j), v in want.items():
        assert dist[i, j] == pytest.approx(v, abs=1e-5), (i, j)
    np.testing.assert_allclose(np.asarray(metrics.floor_distance(pts)), pts[:, 2])
    np.testing.assert_allclose(np.asarray(metrics.bounding_radius(og, mx)),
                               [0.5, np.linalg.norm([0.5, 0.3, 0.2]), 1.2, 1.5], rtol=1e-6)


def _ellipsoid_exact(q, s):
    """float64 bisection for the root of |s q / (s^2 + t)| = 1 (outside points)."""
    y, lo, hi = np.abs(q), 0.0, float(np.max(s) * np.linalg.norm(q) + 1.0)
    for _ in range(100):
        t = 0.5 * (lo + hi)
        lo, hi = (t, hi) if np.linalg.norm(s * y / (s * s + t)) > 1 else (lo, t)
    return np.linalg.norm(y - s * s * y / (s * s + lo))


def test_ellipsoid_newton_is_tight_and_conservative():
    rng = np.random.default_rng(7)
    for s in ((4.0, 0.2, 0.2), (5.0, 5.0, 0.1)):
        s = np.asarray(s)
        u = rng.normal(size=(200, 3))
        surf = u / np.linalg.norm(u, axis=1, keepdims=True) * s
        normal = surf / s ** 2
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        q = surf + normal * rng.uniform(1e-3, 20.0, (200, 1))  # outside, near to far
        ours = np.asarray(jax.jit(metrics.ellipsoid_distance)(jnp.asarray(q, jnp.float32), jnp.asarray(s, jnp.float32)))
        exact = np.array([_ellipsoid_exact(p, s) for p in q])
        assert np.all(ours <= exact + 5e-5) and np.all(ours >= exact - 5e-5)


def test_batched_model_vmap_and_moving_mocap():
    obs = [Obstacle("sphere", (2.0, 0.0, 1.0), (0.5,)), Obstacle("box", (0.0, 3.0, 1.0), (0.5, 0.5, 0.5), mocap=True)]
    world, mx, d, og = _scene(obs)
    radii = jnp.array([0.5, 1.0, 1.5])
    sphere_id = int(og.geom[0])
    mx_b = jax.vmap(lambda r: mx.replace(geom_size=mx.geom_size.at[sphere_id, 0].set(r)))(radii)
    pts = jnp.array([[0.0, 0.0, 1.0], [0.0, 5.0, 1.0]])
    dist = jax.jit(jax.vmap(metrics.obstacle_distance, in_axes=(None, 0, None, None)))(og, mx_b, d, pts)
    np.testing.assert_allclose(np.asarray(dist[:, 0]), 2.0 - np.asarray(radii), atol=1e-6)
    np.testing.assert_allclose(np.asarray(dist[:, 1]), 1.5, atol=1e-6)
    # Moving the mocap box moves its distance field (poses read from geom_xpos after kinematics).
    d2 = jax.jit(mjx.kinematics)(mx, d.replace(mocap_pos=d.mocap_pos.at[0].set(jnp.array([0.0, 4.0, 1.0]))))
    np.testing.assert_allclose(np.asarray(d2.geom_xpos[og.geom[0]]), np.asarray(d.geom_xpos[og.geom[0]]), atol=1e-6)
    assert float(_obstacle_distance(og, mx, d2, pts)[1]) == pytest.approx(0.5, abs=1e-6)


def test_gradient_is_finite_and_matches_finite_differences():
    _, mx, d, og = _scene(ROTATED[:4])
    rng = np.random.default_rng(1)
    pts = np.concatenate([np.asarray(ob.pos) + rng.uniform(-1.5, 1.5, (6, 3)) for ob in ROTATED[:4]])
    pts = jnp.asarray(np.concatenate([pts, np.asarray([ROTATED[0].pos])]), jnp.float32)  # + a sphere centre
    f = jax.jit(lambda p: metrics.obstacle_distance(og, mx, d, p))
    g = jax.jit(jax.grad(lambda p: jnp.sum(metrics.obstacle_distance(og, mx, d, p))))(pts)
    assert np.all(np.isfinite(np.asarray(g)))
    eps = 1e-3
    fd = np.stack([(np.asarray(f(pts + eps * e)) - np.asarray(f(pts - eps * e))) / (2 * eps)
                   for e in np.eye(3, dtype=np.float32)], axis=-1)
    np.testing.assert_allclose(np.asarray(g)[:-1], fd[:-1], atol=2e-2)
    dist, normal = jax.jit(metrics.obstacle_distance_and_normal)(og, mx, d, pts[:-1])
    np.testing.assert_allclose(np.asarray(dist), np.asarray(f(pts[:-1])), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(normal), axis=-1), 1.0, atol=1e-5)
    # Outside, a step along the normal increases the distance by the step (exact distance fields).
    out = np.asarray(dist) > 0.05
    step = np.asarray(f(pts[:-1] + 0.01 * normal)) - np.asarray(dist)
    np.testing.assert_allclose(step[out], 0.01, atol=1e-3)
    # Drone-drone gradient is finite even for coincident drones.
    gd = jax.jit(jax.grad(lambda p: jnp.sum(metrics.drone_distances(p, 0.15))))(jnp.zeros((3, 3)).at[2, 0].set(1.0))
    assert np.all(np.isfinite(np.asarray(gd)))


def test_drone_distances_inactive_and_chunked():
    pos = jnp.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [0.4, 0.0, 1.0]])
    r = jnp.array([0.1, 0.2, 0.1])
    c = np.asarray(_drone_distances(pos, r))
    np.testing.assert_allclose(c, [0.2, 2.6 - 0.3, 0.2], atol=1e-6)
    c = np.asarray(_drone_distances(pos, r, jnp.array([True, True, False])))
    np.testing.assert_allclose(c[:2], [2.7, 2.7], atol=1e-6)
    assert c[2] == metrics.FAR
    one = np.asarray(_drone_distances(pos[:1], 0.1))
    assert one[0] == metrics.FAR
    rng = np.random.default_rng(2)
    p = jnp.asarray(rng.uniform(-5, 5, (37, 3)), jnp.float32)
    act = jnp.asarray(rng.uniform(size=37) > 0.2)
    np.testing.assert_allclose(np.asarray(_drone_distances(p, 0.15, act, chunk=8)),
                               np.asarray(_drone_distances(p, 0.15, act)), atol=1e-6)


def test_clearance_terms_and_from_data():
    obs = [Obstacle("sphere", (2.0, 0.0, 2.0), (0.5,))]
    start = [(0.0, 0.0, 2.0), (0.0, 1.0, 2.0), (0.0, -5.0, 0.5)]
    world, mx, d, og = _scene(obs, start=start)
    pos = jnp.asarray(start, jnp.float32)
    terms = jax.jit(metrics.clearance_terms)(og, mx, d, pos, 0.15)
    np.testing.assert_allclose(np.asarray(terms.drone), [0.7, 0.7, np.sqrt(27.25) - 0.3], atol=1e-5)
    np.testing.assert_allclose(np.asarray(terms.obstacle)[0], 2.0 - 0.5 - 0.15, atol=1e-5)
    np.testing.assert_allclose(np.asarray(terms.floor), [1.85, 1.85, 0.35], atol=1e-6)
    c = np.asarray(_clearance(og, mx, d, pos, 0.15))
    np.testing.assert_allclose(c, [0.7, 0.7, 0.35], atol=1e-5)
    np.testing.assert_allclose(np.asarray(jax.jit(metrics.clearance_from_data)(og, mx, d)), c, atol=1e-5)
    parked = np.asarray(_clearance(og, mx, d, pos, 0.15, jnp.array([True, False, True])))
    np.testing.assert_allclose(parked, [1.35, metrics.FAR, 0.35], atol=1e-5)
    _, mx_nf, d_nf, og_nf = _scene([], start=start, floor=False)
    c_nf = np.asarray(_clearance(og_nf, mx_nf, d_nf, pos, 0.15))
    np.testing.assert_allclose(c_nf, [0.7, 0.7, np.sqrt(27.25) - 0.3], atol=1e-5)


def _clearance_traj(og, mx, d, pos_t, radius):
    per_step = jax.jit(jax.vmap(lambda p: metrics.clearance(og, mx, d, p, radius)))
    return np.asarray(per_step(jnp.asarray(pos_t, jnp.float32)))


def test_two_drones_passing_known_min_clearance():
    # Drone 0 along +x at y = 0, drone 1 along -x at y = 0.5, crossing at x = 0 at sample 20.
    dt, t_len = 0.05, 41
    x = (np.arange(t_len) - 20) * 0.05  # relative motion 2 m/s
    pos = np.zeros((t_len, 2, 3))
    pos[:, 0, 0], pos[:, 1, 0], pos[:, 1, 1], pos[:, :, 2] = x, -x, 0.5, 2.0
    _, mx, d, og = _scene([Obstacle("sphere", (30.0, 30.0, 2.0), (0.5,))], start=pos[0])
    c = _clearance_traj(og, mx, d, pos, 0.15)
    assert c.min() == pytest.approx(0.2, abs=1e-5) and int(np.argmin(c[:, 0])) == 20
    speed = np.full((t_len, 2), 1.0)
    ok = metrics.episode_metrics(c < 0.1, np.zeros((t_len, 2), bool), speed, dt)
    assert ok["sr"] == 1.0 and ok["cr"] == 0.0 and ok["mfct"] == pytest.approx(t_len * dt)
    bad = metrics.episode_metrics(c < 0.3, np.zeros((t_len, 2), bool), speed, dt)
    # clearance < 0.3 <=> centre distance < 0.6 <=> |2 x| < sqrt(0.11): samples 17..23.
    first = 20 - int(np.floor(np.sqrt(0.11) / 2 / 0.05))
    assert bad["sr"] == 0.0 and bad["n_events"] == 2 and bad["n_collided"] == 2
    assert bad["mfct"] == pytest.approx((first + 1) * dt)
    assert bad["cr"] == pytest.approx(2 / (t_len * dt))


def test_drone_touching_sphere_sets_mfct_and_sr():
    dt, t_len = 0.1, 60
    t = (np.arange(t_len) + 1) * dt
    pos = np.zeros((t_len, 2, 3))
    pos[:, 0, 0] = 1.0 * t  # drone 0 flies at 1 m/s toward a sphere at x = 5 (r = 1): clearance 3.85 - x
    pos[:, 1, 1] = 10.0  # drone 1 hovers far away
    pos[:, :, 2] = 2.0
    _, mx, d, og = _scene([Obstacle("sphere", (5.0, 0.0, 2.0), (1.0,))], start=pos[0])
    c = _clearance_traj(og, mx, d, pos, 0.15)
    m = metrics.episode_metrics(c < 0.0, np.zeros((t_len, 2), bool), None, dt, pos_w=pos)
    assert m["mfct"] == pytest.approx(3.9, abs=1e-6)  # first x > 3.85 is sample 38, t = 3.9 s
    assert m["sr"] == 0.5 and m["n_collided"] == 1 and m["n_events"] == 1
    # Speed from positions: drone 0 flies 1 m/s up to and including its first violation; drone 1 is still (0).
    assert m["speed"] == pytest.approx(0.5, abs=1e-6)


def test_repeated_violations_count_as_events():
    v = np.zeros((10, 3), bool)
    v[[1, 2, 4, 7, 8, 9], 0] = True  # three entries: at samples 1, 4, 7
    v[0, 1] = True  # violating at the very first sample: one event
    m = metrics.episode_metrics(v, np.zeros(3, bool), np.ones((10, 3)), 0.5)
    assert m["n_events"] == 4 and m["cr"] == pytest.approx(4 / 5.0)
    assert m["mfct"] == pytest.approx((2 * 0.5 + 1 * 0.5) / 2)
    assert m["sr"] == pytest.approx(1 / 3) and m["episode_s"] == 5.0
    # Freeze-on-collision: an agent's first violation is its only event (a moving obstacle passing through a
    # frozen drone is not a new collision); the other metrics do not change.
    f = metrics.episode_metrics(v, np.zeros(3, bool), np.ones((10, 3)), 0.5, freeze=True)
    assert f["n_events"] == 2 == f["n_collided"] and f["cr"] == pytest.approx(2 / 5.0)
    assert {k: f[k] for k in f if k not in ("n_events", "cr")} == {k: m[k] for k in m if k not in ("n_events", "cr")}
    # A frozen agent that stays in violation (static obstacles) has one event either way.
    still = np.zeros((10, 2), bool)
    still[3:, 0] = True
    assert (metrics.episode_metrics(still, np.zeros(2, bool), np.ones((10, 2)), 0.5)["n_events"] == 1
            == metrics.episode_metrics(still, np.zeros(2, bool), np.ones((10, 2)), 0.5, freeze=True)["n_events"])


def test_no_collision_arrival_and_speed():
    t_len, dt = 20, 0.1
    v = np.zeros((t_len, 3), bool)
    arrived = np.zeros((t_len, 3), bool)
    arrived[12:, 0] = True  # arrives at sample 12 and stays
    arrived[5, 1] = True  # passes through the goal radius once
    speed = np.tile(np.array([2.0, 1.0, 3.0]), (t_len, 1))
    speed[13:, 0] = 0.0  # hovering after arrival (sample 12 is the step into the goal: flown)
    speed[6:, 1] = 100.0  # drone 1 is not flying after its arrival at sample 5
    m = metrics.episode_metrics(v, arrived, speed, dt)
    assert m["sr"] == 1.0 and m["cr"] == 0.0 and m["mfct"] == pytest.approx(t_len * dt)
    assert m["arrival"] == pytest.approx(2 / 3) and m["arrival_safe"] == pytest.approx(2 / 3)
    assert m["speed"] == pytest.approx((2.0 + 1.0 + 3.0) / 3)
    final = metrics.episode_metrics(v, arrived.any(0), speed[:, ::-1].copy(), dt, np.array([True, False, True]))
    assert final["n_agents"] == 2 and final["arrival"] == 0.5
    assert final["speed"] == pytest.approx((3.0 + 2.0 * 13 / 20) / 2)  # (N,) arrived: every sample is flown
    assert all(isinstance(final[k], float) for k in metrics.METRIC_KEYS)
    assert isinstance(final["n_events"], int)


def _random_episode(seed, t_len=40, n=7):
    rng = np.random.default_rng(seed)
    v = rng.uniform(size=(t_len, n)) < 0.08
    v[:, 0] = False  # at least one safe agent
    arrived_now = rng.uniform(size=(t_len, n)) < 0.05
    speed = rng.uniform(0, 3, (t_len, n)).astype(np.float32)
    active = rng.uniform(size=n) > 0.2
    active[0] = True
    return v, arrived_now, speed, active


def test_accumulator_matches_episode_metrics_in_scan():
    dt = 1.0 / 15.0
    v, arrived_now, speed, active = _random_episode(3)
    t_len, n = v.shape
    flying = np.random.default_rng(4).uniform(size=(t_len, n)) < 0.7

    @functools.partial(jax.jit, static_argnames="freeze")
    def run(v, arrived_now, speed, flying, use_flying, freeze):
        def body(acc, x):
            k, vi, ai, si, fi = x
            f = jnp.where(use_flying, fi, ~acc.ever_violated & ~acc.arrived)
            return acc.update(vi, ai, si, (k + 1).astype(jnp.float32) * dt, f, freeze=freeze), None

        acc = metrics.MetricAccumulator.init(n, jnp.asarray(active))
        acc, _ = jax.lax.scan(body, acc, (jnp.arange(t_len), v, arrived_now, speed, flying))
        return acc.finalize(t_len * dt)

    for use_flying, freeze in ((False, False), (True, False), (False, True)):
        ref = metrics.episode_metrics(v, arrived_now, speed, dt, active, flying=flying if use_flying else None,
                                      freeze=freeze)
        got = metrics.to_floats(run(v, arrived_now, speed, flying, use_flying, freeze))
        causes = {f"n_first_{c}" for c in metrics.CAUSES[1:]}
        assert set(got) == set(ref) | causes and set(metrics.METRIC_KEYS) <= set(ref)
        assert all(got[c] == 0 for c in causes)  # no cause given: every first violation counts as unknown
        assert ref["n_collided"] > 0 and 0 < ref["sr"] < 1
        assert (ref["n_events"] == ref["n_collided"]) if freeze else (ref["n_events"] > ref["n_collided"])
        for k in ref:
            assert got[k] == pytest.approx(ref[k], rel=1e-5, abs=1e-6), k
    # The default flying rule of update() is the same as episode_metrics'.
    acc = metrics.MetricAccumulator.init(n, jnp.asarray(active))
    for k in range(t_len):
        acc = acc.update(v[k], arrived_now[k], speed[k], (k + 1) * dt)
    got = metrics.to_floats(acc.finalize(t_len * dt))
    ref = metrics.episode_metrics(v, arrived_now, speed, dt, active)
    for k in ref:
        assert got[k] == pytest.approx(ref[k], rel=1e-5, abs=1e-6), k


def test_first_violation_cause_is_kept_per_agent():
    # Four agents: 0 grazes a drone then later the floor (first cause: drone), 1 hits an obstacle, 2 the floor,
    # 3 never violates. The cause is the smallest clearance at the sample of the first violation.
    far = jnp.full((4,), 9.0)
    samples = [
        metrics.Clearance(drone=jnp.array([0.05, 9.0, 9.0, 9.0]), obstacle=far, floor=far),
        metrics.Clearance(drone=far, obstacle=jnp.array([9.0, 0.02, 9.0, 9.0]),
                          floor=jnp.array([0.01, 0.5, 9.0, 9.0])),
        metrics.Clearance(drone=jnp.array([9.0, 9.0, 0.08, 9.0]), obstacle=jnp.array([9.0, 9.0, 0.06, 9.0]),
                          floor=jnp.array([9.0, 0.0, 0.03, 9.0])),
    ]
    acc = metrics.MetricAccumulator.init(4)
    for k, c in enumerate(samples):
        acc = acc.update(c.total < 0.1, jnp.zeros(4, bool), jnp.ones(4), (k + 1) * 0.1, freeze=True,
                         cause=metrics.violation_cause(c))
    assert acc.first_cause.tolist() == [1, 2, 3, 0]
    m = metrics.to_floats(acc.finalize(0.3))
    assert (m["n_first_drone"], m["n_first_obstacle"], m["n_first_floor"]) == (1, 1, 1) and m["n_collided"] == 3
    # an inactive agent's first violation is not counted
    acc = metrics.MetricAccumulator.init(4, jnp.array([True, False, True, True]))
    for k, c in enumerate(samples):
        acc = acc.update(c.total < 0.1, jnp.zeros(4, bool), jnp.ones(4), (k + 1) * 0.1, cause=metrics.violation_cause(c))
    m = metrics.to_floats(acc.finalize(0.3))
    assert (m["n_first_drone"], m["n_first_obstacle"], m["n_first_floor"]) == (1, 0, 1)


def test_episode_metrics_jax_inputs_are_jittable():
    v, arrived_now, speed, active = _random_episode(5)
    ref = metrics.episode_metrics(v, arrived_now, speed, 0.1, active)
    got = jax.jit(lambda *a: metrics.episode_metrics(*a, 0.1, jnp.asarray(active)))(
        jnp.asarray(v), jnp.asarray(arrived_now), jnp.asarray(speed))
    assert isinstance(got["sr"], jax.Array)
    for k in ref:
        assert float(got[k]) == pytest.approx(ref[k], rel=1e-5, abs=1e-6), k
