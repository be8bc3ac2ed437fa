"""`panodp render` (panodp_mjx/studies/render.py and its pieces: replay, render_camera, overlays, gl): overlays on
synthetic trajectories, attitude replay, frame timing, and a tiny end-to-end offscreen render that must decode back
(skipped when no OpenGL backend works)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from panodp_mjx import errors
from panodp_mjx.config import DynamicsConfig
from panodp_mjx.studies import gl, overlays, render, render_camera, replay

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def synthetic_trajectory(collided_at_end):
    """6 drones on a 3 x 2 grid at z = 2 m, 3 samples; drones in `collided_at_end` collide at sample 2."""
    n, t = 6, 3
    grid = np.array([[x, y, 2.0] for y in (-3.0, 3.0) for x in (-6.0, 0.0, 6.0)])
    pos = np.repeat(grid[None], t, axis=0)
    collided = np.zeros((t, n), bool)
    collided[2, list(collided_at_end)] = True
    arrived = np.zeros((t, n), bool)
    arrived[2, 5] = True
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t, n, 1))
    return replay.Trajectory(t=np.arange(t) / 15.0, pos_w=pos, yaw=np.zeros((t, n)),
                             rot_wb=np.tile(np.eye(3), (t, n, 1, 1)), quat=quat, collided=collided, arrived=arrived)


def red_near(frame, px, radius):
    u, v = int(round(px[0])), int(round(px[1]))
    win = frame[max(0, v - radius):v + radius + 1, max(0, u - radius):u + radius + 1].astype(int)
    return np.sum((win[..., 0] > 200) & (win[..., 1] < 70) & (win[..., 2] < 70))


def test_collision_marks_exactly_on_collided_drones():
    traj = synthetic_trajectory({1, 3})
    w, h = 320, 240
    cam = render_camera.CameraPose.top_down((0.0, 0.0, 0.0), 30.0, 45.0, w, h)
    px, inside = cam.project(traj.pos_w[2])
    assert inside.all()
    # Top-down camera: world +x is image right, +y is image up.
    assert px[2, 0] > px[1, 0] > px[0, 0] and px[0, 1] > px[3, 1]
    frame = overlays.overlay_frame(np.zeros((h, w, 3), np.uint8), cam, traj, 2, title="test", hud=False)
    r = int(overlays.mark_half_size(w, h))
    for i in range(traj.n_drones):
        if i in (1, 3):
            assert red_near(frame, px[i], r) > 10, f"no X on collided drone {i}"
        else:
            assert red_near(frame, px[i], r) == 0, f"X on drone {i}, which did not collide"
    before = overlays.overlay_frame(np.zeros((h, w, 3), np.uint8), cam, traj, 1, hud=False)
    assert all(red_near(before, p, r) == 0 for p in px)  # nobody has collided yet at sample 1
    assert traj.success_rate(2) == pytest.approx(4 / 6) and traj.success_rate(1) == 1.0
    np.testing.assert_array_equal(traj.state(2), [0, 2, 0, 2, 0, 1])


def test_projection_matches_camera_geometry():
    cam = render_camera.CameraPose.top_down((1.0, 2.0, 0.0), 20.0, 90.0, 200, 100)
    px, inside = cam.project(np.array([[1.0, 2.0, 0.0], [1.0, 22.0, 0.0], [1.0, 2.0, 25.0]]))
    np.testing.assert_allclose(px[0], [100.0, 50.0], atol=1e-9)  # straight below: frame centre
    assert px[1, 1] < 0 and not inside[1]  # 20 m north at 20 m height with fovy 90: beyond the top edge
    assert not inside[2]  # behind the camera


def test_replay_thrust_lag_and_attitude():
    dyn = DynamicsConfig()
    steps, n = 60, 2
    cmd = np.zeros((steps, n, 3))
    cmd[:, 0, 0] = 3.0  # drone 0 accelerates along +x
    cmd[:, 1, 0] = 100.0  # drone 1 is clipped to max_accel
    frozen = np.zeros((steps, n), bool)
    frozen[30:, 1] = True
    thrust = replay.replay_thrust(cmd, frozen, dyn)
    g = dyn.gravity_mps2
    k = 0.5 * sum(dyn.lag_rate)
    np.testing.assert_allclose(thrust[0, 0], [3.0 * (1 - np.exp(-k * dyn.ctrl_dt)), 0.0, g], rtol=1e-9)
    np.testing.assert_allclose(thrust[-1, 0], [3.0, 0.0, g], atol=1e-6)
    assert np.linalg.norm(thrust[29, 1, :2]) <= dyn.max_accel_mps2 + 1e-9
    np.testing.assert_allclose(thrust[30:, 1], np.broadcast_to([0.0, 0.0, g], (steps - 30, 3)))

    class Steps:  # the StepInfo fields Trajectory.from_steps reads
        pos_w = np.zeros((steps, n, 3))
        yaw = np.zeros((steps, n))
        accel_cmd_w = cmd
        violation = np.zeros((steps, n), bool)
        arrived = np.zeros((steps, n), bool)

    Steps.frozen = frozen

    class Info:
        start_w = np.zeros((n, 3))
        goal_w = np.array([[10.0, 0.0, 0.0], [10.0, 0.0, 0.0]])

    traj = replay.Trajectory.from_steps(Info, Steps, dyn)
    assert traj.n_samples == steps + 1
    z_b = traj.rot_wb[-1, 0, :, 2]
    assert z_b[0] > 0.25 and abs(z_b[1]) < 1e-9  # thrust axis tilted forward (+x)
    np.testing.assert_allclose(np.linalg.norm(traj.quat, axis=-1), 1.0, atol=1e-9)
    assert traj.collided[31:, 1].all() and not traj.collided[:, 0].any()


def test_frame_samples_timing_hold_and_cut():
    traj = synthetic_trajectory(set())
    traj = replay.Trajectory(**{**traj.__dict__, "t": np.arange(3) * (1 / 15.0)})
    cfg = render.VideoConfig(fps=30.0, hold_s=0.1)
    idx = render.frame_samples(traj, cfg, 1 / 15.0)
    np.testing.assert_array_equal(idx, [0, 0, 1, 2, 2, 2, 2, 2])  # 2 samples * 2 frames, nearest, + 3 held
    cut = render.frame_samples(traj, render.VideoConfig(fps=15.0, max_frames=2), 1 / 15.0)
    np.testing.assert_array_equal(cut, [0, 1])


def decode_video(path):
    """(T, H, W, 3) uint8 frames of a video file (imageio-ffmpeg; mediapy.read_video passes -vsync, which
    ffmpeg >= 7 no longer accepts)."""
    import imageio_ffmpeg
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader])


def _gl_backend():
    for backend in ("egl", "osmesa"):
        ok, why = gl.gl_backend_available(backend)
        if ok:
            return backend, ""
    return None, why


@pytest.mark.slow  # simulate, render, encode and decode a whole video: end to end
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # subprocess = fork + exec: safe
def test_small_render_decodes_back(tmp_path):
    backend, why = _gl_backend()
    if backend is None:
        pytest.skip(f"no offscreen OpenGL backend ({why}); {gl.GL_HELP}")
    out = tmp_path / "tiny.mp4"
    env = {**os.environ, "MUJOCO_GL": backend, "JAX_PLATFORMS": "cpu"}
    cmd = [sys.executable, "-m", "panodp_mjx.cli", "render", "--layout", "circle-swap", "--agents", "4",
           "--density", "0.3", "--episode-s", "0.7", "--width", "160", "--height", "120", "--frames", "10",
           "--pano-agents", "0", "--out", str(out)]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    video = decode_video(out)
    assert video.shape == (10, 120, 160, 3)
    assert video.std() > 10 and len(np.unique(video[0].reshape(-1, 3), axis=0)) > 50  # not blank
    assert not np.array_equal(video[0][:40], video[-1][:40])  # the HUD clock (and drones) change


@pytest.mark.slow  # simulate, save and render a trajectory: end to end
def test_saved_trajectory_round_trip_and_mismatch(tmp_path):
    from panodp_mjx.studies import episode
    from panodp_mjx.sim import layouts
    from panodp_mjx.config import EvalConfig, SceneConfig
    from panodp_mjx.controllers import make
    world = layouts.make_scene(SceneConfig(n_agents=3, density=0.3, seed=0))
    res = episode.run_episode(world, make("goal"), seed=0, ev=EvalConfig(episode_s=0.4), record=True,
                              progress=False)
    meta = {"agents": 3, "seed": 0, "controller": "goal"}
    path = replay.save_trajectory(str(tmp_path / "t.npz"), res, meta)
    back = replay.load_trajectory(path, world, meta)
    assert back.steps == res.steps and back.metrics == res.metrics
    np.testing.assert_array_equal(back.trajectory.pos_w, res.trajectory.pos_w)
    np.testing.assert_array_equal(back.trajectory.frozen, res.trajectory.frozen)
    with pytest.raises(errors.RenderError, match="other scene arguments"):
        replay.load_trajectory(path, world, {**meta, "seed": 1})
    with pytest.raises(errors.RenderError, match="no such file"):
        replay.load_trajectory(str(tmp_path / "missing.npz"), world, meta)


def _render_config(*argv):
    from panodp_mjx import cli
    return cli.render_config(cli.build_parser().parse_args(["render", *argv]))


def test_render_flags_map_onto_the_config_as_before():
    """The flags of the small-render test above give the same video settings the old parser's namespace did."""
    cfg = _render_config("--layout", "circle-swap", "--agents", "4", "--density", "0.3", "--episode-s", "0.7",
                         "--width", "160", "--height", "120", "--frames", "10", "--pano-agents", "0", "--out", "t.mp4")
    assert cfg == render.RenderConfig(agents=4, density=0.3, episode_s=0.7, out="t.mp4",
                                      video=render.VideoConfig(width=160, height=120, max_frames=10, pano_agents=(0,)))
    assert render.RenderConfig() == _render_config() and render.RenderConfig().speed == 2.0
    assert render.RenderConfig().agents == 16 and render.RenderConfig().video == render.VideoConfig()
    cfg = _render_config("--speed", "rand", "--elevation", "-55", "--pano-agents", "none", "--view", "chase",
                         "--agent", "2", "--frusta", "--fps", "6", "--speedup", "3", "--pano-every", "2", "--at", "6")
    assert cfg.speed is None and cfg.at == 6.0
    assert cfg.video == render.VideoConfig(elevation_deg=-55.0, pano_agents=(), view="chase", agent=2, frusta=True,
                                           fps=6.0, speedup=3.0, pano_every=2)


def test_render_set_reaches_nested_fields_and_bad_keys_are_refused_by_name(tmp_path):
    from panodp_mjx.errors import ConfigError
    cfg = _render_config("--set", "video.msaa=0", "--set", "video.hold_s=0", "--set", "agents=8", "--width", "320")
    assert (cfg.video.msaa, cfg.video.hold_s, cfg.agents, cfg.video.width) == (0, 0.0, 8, 320)
    path = tmp_path / "r.yaml"
    path.write_text("controller: orca\nvideo:\n  view: chase\n")
    assert _render_config("--config", str(path)).video.view == "chase"
    for argv, message in ((["--set", "video.widht=3"], r"RenderConfig.video: unknown key\(s\) \['widht'\]"),
                          (["--set", "video.view=top"], r"VideoConfig.view: 'top' is not one of 'overhead', 'chase'"),
                          (["--set", "layout=train"], r"RenderConfig.layout: 'train' is not one of"),
                          (["--set", "agents=0"], r"RenderConfig.agents: must be an integer in \[1, "),
                          (["--set", "speed=-1"], r"RenderConfig.speed: must be > 0"),
                          (["--set", "episode_s=4000"], r"RenderConfig.episode_s: must be in \(0, 3600\]"),
                          (["--set", "backend=cuda"], r"RenderConfig.backend: 'cuda' is not one of"),
                          (["--set", "camera_width=0"], r"RenderConfig.camera_width: must be an integer >= 1")):
        with pytest.raises(ConfigError, match=message):
            _render_config(*argv)


def test_bad_render_config_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    from panodp_mjx import cli
    monkeypatch.setattr(render, "run", lambda cfg: (_ for _ in ()).throw(AssertionError("rendered")))
    assert cli.main(["render", "--set", "video.fps=0", "--out", str(tmp_path / "v.mp4")]) == 2
    err = capsys.readouterr().err
    assert "VideoConfig.fps: must be > 0, got 0" in err and err.count("\n") == 1
    assert cli.main(["render", "--set", "out=" + str(tmp_path / "v.txt")]) == 2  # --set outputs are checked too
    assert "the file name must end in .mp4" in capsys.readouterr().err
