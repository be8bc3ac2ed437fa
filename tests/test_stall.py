"""panodp_mjx.studies.stall: the end-of-episode summary of unfinished drones, on a hand-made trajectory file."""

import json

import numpy as np

from panodp_mjx.studies import stall


def _trajectory(path):
    T, N = 20, 4
    ang = np.arange(N) * np.pi / 2
    start = np.stack([10 * np.cos(ang), 10 * np.sin(ang), np.full(N, 2.0)], -1)
    pos = np.repeat(start[None], T, 0).astype(np.float32)
    vel = np.zeros((T, N, 3), np.float32)
    goal_dir = -start[:, :2] / 10  # toward the ring centre (and the antipodal goal)
    gv = np.zeros((T, N, 3), np.float32)
    gv[..., :2] = goal_dir
    vel[-1, 2, :2] = 0.5 * goal_dir[2]  # drone 2: moving toward its goal
    vel[-1, 3, :2] = -0.05 * goal_dir[3]  # drone 3: stalled, drifting backwards
    pos[-1, 2, :2] = 0.5 * start[2, :2]  # 15 m from its goal, 5 m from the centre
    arrived = np.zeros((T, N), bool)
    arrived[12:, 0] = True
    frozen = np.zeros((T, N), bool)
    frozen[5:, 1] = True
    np.savez(path, step_pos_w=pos, step_vel_w=vel, step_goal_vel_w=gv, step_arrived=arrived, step_frozen=frozen,
             step_clear_drone=np.full((T, N), 3.0, np.float32), step_clear_obstacle=np.full((T, N), 1.0, np.float32),
             meta=json.dumps({"layout": "circle-swap", "controller": "test", "speed": 1.0, "seed": 0}))


def test_summary_counts_and_geometry(tmp_path):
    p = tmp_path / "t.npz"
    _trajectory(p)
    s = stall.summarize(np.load(p))
    assert (s["drones"], s["steps"], s["unfinished"], s["stalled"]) == (4, 20, 2, 1)
    assert s["timeline"][-1] == {"fraction": 1.0, "arrived": 1, "collided": 1, "moving": 1}
    assert s["timeline"][4]["arrived"] == 0 and s["timeline"][4]["collided"] == 1
    assert s["ring_radius_m"] == 10.0
    # drone 2 heads to its goal (cos 1), drone 3 away from it (cos -1): percentiles 10 / 50 / 90 of {-1, 1}
    assert np.allclose(s["cos_velocity_goal"], [-0.8, 0.0, 0.8], atol=1e-6)
    assert np.isclose(np.median([5.0, 10.0]), s["from_centre_m"][1])
    assert np.isclose(s["to_goal_m"][1], np.median([15.0, 20.0]))
    assert np.allclose(s["closest_to_centre_m"], [5.5, 7.5, 9.5]) and s["closest_to_centre_arrived_m"] == [10.0] * 3
    assert s["angle_from_start_deg"] == [0.0] * 3  # moved radially only
    assert s["neighbours_within_3m"] == [0.0] * 3


def test_cli_refuses_a_file_that_is_not_a_trajectory(tmp_path, capsys):
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    assert stall.main([str(p)]) == 2
    assert "missing" in capsys.readouterr().err
    _trajectory(tmp_path / "t.npz")
    assert stall.main([str(tmp_path / "t.npz"), "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["unfinished"] == 2
