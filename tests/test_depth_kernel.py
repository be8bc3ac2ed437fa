"""The fused Pallas depth kernel against MuJoCo's float64 mj_ray (interpret mode on the CPU; Triton on a GPU)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.sim import depth_kernel, raycast, sensing
from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import ConfigError, SensorConfig, from_dict
from test_raycast import (D_MAX, SMALL_SENSOR, TOL_M, drone_origins, make_scene, mj_ray_depth, random_rotation,
                          two_sized_worlds)


def kernel_depth(geoms, sensor, mx, d, origin, R_wb, **kw):
    return np.asarray(jax.jit(lambda mx, d, o, R: depth_kernel.sense_depth(geoms, mx, d, o, R, sensor, **kw))(
        mx, d, origin, R_wb))


def reference(world, data, origin, R_wb, sensor, bodies=None):
    dirs_w = np.einsum("nij,chwj->nchwi", R_wb, camera_dirs_b(sensor))
    bodies = world.info.drone_body if bodies is None else bodies
    return mj_ray_depth(world.model, data, origin, dirs_w, bodies, sensor.geomgroup, sensor.d_max_m)


@pytest.mark.parametrize("gathered", [False, True])
def test_kernel_matches_mj_ray_every_type_interpret(gathered):
    """All geom types, floor, peers, a moved mocap body; image sides not multiples of the tile (padding cropped);
    both candidate layouts (indices into the type tables, contiguous per-drone rows)."""
    sensor = SMALL_SENSOR  # 16 x 12 per camera: tiles of 16 x 16 pad the rows
    world, data, mx, d = make_scene(3)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
    origin = drone_origins(world, data)
    R_wb = random_rotation(np.random.default_rng(5), origin.shape[0]).astype(np.float32)
    got = kernel_depth(geoms, sensor, mx, d, origin, R_wb, tile=(8, 8), gathered=gathered)
    ref = reference(world, data, origin, R_wb, sensor)
    assert got.shape == (origin.shape[0], sensor.n_cams, sensor.height, sensor.width)
    np.testing.assert_allclose(got, ref, atol=TOL_M, rtol=0)
    assert (ref < D_MAX).mean() > 0.3 and (ref == D_MAX).any(), "scene must have hits and misses"


@pytest.mark.slow  # the interpret-mode kernel over vmapped worlds (parity stays in the default tier)
def test_kernel_self_index_subset_and_vmap_over_worlds():
    """Rows for a subset of drones see everyone but themselves; per-world sizes under vmap are honoured."""
    sensor = SensorConfig(width=8, height=8, fov_deg=100.0)
    world, data, mx, d = make_scene(4, n_drones=3, n_obs=16)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
    origin = drone_origins(world, data)
    R_wb = random_rotation(np.random.default_rng(6), 3).astype(np.float32)
    sel = np.array([2, 0])
    got = kernel_depth(geoms, sensor, mx, d, origin[sel], R_wb[sel], self_index=jnp.asarray(sel))
    ref = reference(world, data, origin[sel], R_wb[sel], sensor, bodies=world.info.drone_body[sel])
    np.testing.assert_allclose(got, ref, atol=TOL_M, rtol=0)

    mx_b, axes, d_b, hosts = two_sized_worlds(world, data, mx, d, 1.5)
    fn = jax.vmap(lambda mx_w, d_w: depth_kernel.sense_depth(geoms, mx_w, d_w, origin, R_wb, sensor),
                  in_axes=(axes, 0))
    both = np.asarray(jax.jit(fn)(mx_b, d_b))
    assert not np.allclose(both[0], both[1])
    dirs_w = np.einsum("nij,chwj->nchwi", R_wb, camera_dirs_b(sensor))
    for w, (m_w, data_w) in enumerate(hosts):
        ref = mj_ray_depth(m_w, data_w, origin, dirs_w, world.info.drone_body, sensor.geomgroup, sensor.d_max_m)
        np.testing.assert_allclose(both[w], ref, atol=TOL_M, rtol=0)


def test_candidate_limit_only_hides_far_geoms():
    """kernel_candidates below the count in range: geoms can only disappear (never nearer than exact), some do."""
    exact_s = SensorConfig(width=8, height=8)
    world, data, mx, d = make_scene(9, n_drones=3, n_obs=24)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, exact_s)
    origin = drone_origins(world, data)
    R_wb = random_rotation(np.random.default_rng(9), 3).astype(np.float32)
    exact = kernel_depth(geoms, exact_s, mx, d, origin, R_wb)
    np.testing.assert_allclose(exact, reference(world, data, origin, R_wb, exact_s), atol=TOL_M, rtol=0)
    few = kernel_depth(geoms, SensorConfig(width=8, height=8, kernel_candidates=1), mx, d, origin, R_wb)
    assert np.all(few >= exact - TOL_M) and np.any(few > exact + TOL_M)


def test_tile_cones_contain_their_pixels():
    sensor = SensorConfig(width=24, height=12)
    tile = depth_kernel.kernel_tile(sensor, (8, 16))
    cones = depth_kernel.tile_cones(sensor, tile)
    dirs = camera_dirs_b(sensor)
    th, tw = tile
    for c in range(sensor.n_cams):
        for i in range(cones.shape[1]):
            for j in range(cones.shape[2]):
                px = dirs[c, i * th:(i + 1) * th, j * tw:(j + 1) * tw].reshape(-1, 3)
                assert (px @ cones[c, i, j, :3] >= cones[c, i, j, 3]).all()
    with pytest.raises(ValueError, match="powers of two"):
        depth_kernel.kernel_tile(sensor, (12, 16))


def test_backend_is_validated_and_resolved():
    with pytest.raises(ConfigError, match=r"SensorConfig.backend: 'cuda' is not one of 'auto', 'jax', 'kernel'"):
        from_dict(SensorConfig, {"backend": "cuda"}, where="x.yaml")
    expected = "kernel" if jax.default_backend() == "gpu" else "jax"
    assert sensing.resolve_backend(SensorConfig()) == expected
    assert sensing.resolve_backend(SensorConfig(backend="kernel")) == "kernel"
    assert sensing.resolve_backend(SensorConfig(backend="jax")) == "jax"


@pytest.mark.gpu
@pytest.mark.parametrize("gathered", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_matches_mj_ray_on_gpu(seed, gathered):
    """The Triton kernel on the GPU, full-size cameras, every geom type, both candidate layouts: within TOL_M on
    >= 99.99 % of pixels."""
    sensor = SensorConfig()
    world, data, mx, d = make_scene(50 + seed, n_drones=6, n_obs=40)
    geoms = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
    origin = drone_origins(world, data)
    R_wb = random_rotation(np.random.default_rng(60 + seed), origin.shape[0]).astype(np.float32)
    got = kernel_depth(geoms, sensor, mx, d, origin, R_wb, gathered=gathered)
    ref = reference(world, data, origin, R_wb, sensor)
    assert (np.abs(got - ref) <= TOL_M).mean() >= 0.9999


@pytest.mark.slow  # depth exports through the CLI with both backends: end to end
def test_depth_export_backends_agree_and_cli_backend_option(tmp_path, monkeypatch):
    from panodp_mjx import cli
    from panodp_mjx.sim import depth_export
    from panodp_mjx.errors import PanoDPError
    scene_xml = str(tmp_path / "s.xml")
    assert cli.main(["scene", "--layout", "circle-swap", "--agents", "4", "--seed", "0", "--out", scene_xml]) == 0
    depth = {}
    for b in ("jax", "kernel"):
        path = depth_export.export_depth(scene_xml, 1, str(tmp_path / f"d_{b}.npz"),
                                         sensor=SensorConfig(width=16, height=16, backend=b))
        depth[b] = np.load(path)["depth"]
    assert (depth["jax"] < D_MAX).mean() > 0.2
    np.testing.assert_allclose(depth["kernel"], depth["jax"], atol=TOL_M, rtol=0)
    seen = {}
    monkeypatch.setattr(depth_export, "export_depth", lambda scene, agent, out, sensor: seen.update(s=sensor) or out)
    assert cli.main(["depth", "--scene", scene_xml, "--out", str(tmp_path / "x.npz"), "--backend", "kernel"]) == 0
    assert seen["s"].backend == "kernel"
    args = cli.build_parser().parse_args(["eval", "--controller", "goal", "--backend", "kernel"])
    with pytest.raises(PanoDPError, match="EvalRun.backend: applies to panodp, dpd, no_gru"):
        cli.eval_config(args)
    args = cli.build_parser().parse_args(["eval", "--controller", "panodp", "--backend", "jax"])
    assert cli.eval_config(args).controller_kwargs() == {"backend": "jax"}
