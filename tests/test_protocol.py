"""Stress-test protocols (panodp_mjx/studies/protocol.py): parameters, episode rule, signatures, bad input (CPU, < 5 s)."""

from __future__ import annotations

import os

import pytest

from panodp_mjx.studies import protocol as proto_lib, stress
from panodp_mjx import cli
from panodp_mjx.sim import scene
from panodp_mjx.cli import build_parser
from panodp_mjx.config import ConfigError, DynamicsConfig, EvalConfig, SceneConfig


def test_v1_is_the_previous_benchmark():
    v1 = proto_lib.get_protocol("v1")
    ev, sc = v1.eval_config(), SceneConfig(**v1.scene_overrides())
    base_ev, base_sc = EvalConfig(), SceneConfig()
    assert ev == base_ev
    for k in v1.scene_overrides():
        assert getattr(sc, k) == getattr(base_sc, k)
    assert scene.episode_length_s(scene.ring_radius(64), ev) == pytest.approx(1.6 * 2 * 20.4 / 0.75)


def test_paper_protocol_parameters_and_episode_rule():
    p = proto_lib.get_protocol("paper")
    assert p.margin_m == 0.1 and 0.1 <= p.margin_m <= 0.3  # inside the learned policies' training range
    ev = p.eval_config()
    assert ev.margin_m == 0.1 and ev.episode_speed == "mean" and ev.max_episode_s == 80.0
    dyn = DynamicsConfig()
    r = {n: scene.ring_radius(n, SceneConfig(**p.scene_overrides())) for n in (64, 256, 512)}
    # random speed: v = mean of U[0.75, 3.25] = 2 m/s -> 2 * 2R / 2 = 2R, capped at 80 s
    assert scene.episode_length_s(r[64], ev, dyn) == pytest.approx(2 * r[64])  # 40.8 s (paper implies >= 40.0)
    assert scene.episode_length_s(r[512], ev, dyn) == 80.0
    # fixed speed v: min(80, 4R/v); panel (c) of the paper implies ~163 / v at N = 256
    ev3 = p.eval_config(speed_mps=3.0)
    assert scene.episode_length_s(r[256], ev3, dyn) == pytest.approx(4 * r[256] / 3.0)
    assert scene.episode_length_s(r[256], p.eval_config(speed_mps=0.75), dyn) == 80.0
    assert SceneConfig(**p.scene_overrides()).clear_radius_m == p.clear_radius_m


def test_unknown_protocol_is_a_clear_error(capsys):
    with pytest.raises(ConfigError, match=r"unknown protocol 'v2'; allowed: v1, paper"):
        proto_lib.get_protocol("v2")
    for argv in (["eval", "--controller", "goal", "--protocol", "v2"], ["bench", "stress", "--protocol", "v2"]):
        with pytest.raises(SystemExit) as e:
            build_parser().parse_args(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "--protocol" in err and "'v1'" in err and "'paper'" in err
    with pytest.raises(ConfigError, match="StressConfig.protocol: unknown protocol 'bogus'; allowed: v1, paper"):
        stress.StressConfig(protocol="bogus", quick=True)
    assert cli.main(["bench", "stress", "--quick", "--set", "protocol=bogus"]) == 2
    assert "unknown protocol 'bogus'" in capsys.readouterr().err


def test_eval_config_checks_the_new_fields():
    with pytest.raises(ConfigError, match="episode_speed"):
        EvalConfig(episode_speed="max")
    with pytest.raises(ConfigError, match="margin_m"):
        EvalConfig(margin_m=-0.1)


def test_signature_names_the_protocol_and_old_v1_files_still_match():
    cfg, ev = stress.RunConfig(64, 1.0), EvalConfig()
    v1, paper = proto_lib.get_protocol("v1"), proto_lib.get_protocol("paper")
    s_v1 = stress._signature(cfg, 3, 0, v1.eval_config(), DynamicsConfig(), protocol=v1)
    s_p = stress._signature(cfg, 3, 0, paper.eval_config(), DynamicsConfig(), protocol=paper)
    assert s_v1["protocol"] == "v1" and s_p["protocol"] == "paper" and s_p["protocol_params"] == paper.as_dict()
    legacy = {k: v for k, v in s_v1.items() if k != "protocol"}  # a run file from before protocols existed
    assert stress.signature_matches(legacy, s_v1) and not stress.signature_matches(legacy, s_p)
    # even with the same EvalConfig, the paper signature never equals the v1 one (scene fields differ)
    s_p_same_ev = stress._signature(cfg, 3, 0, ev, DynamicsConfig(), protocol=paper)
    assert not stress.signature_matches(s_v1, s_p_same_ev)


def test_tables_and_out_dirs_keep_protocols_apart(tmp_path):
    cfg = stress.RunConfig(8, 0.5, None)
    panels = [stress._panel("a", "(a) tiny", "(a) tiny", [(cfg, "N=8", "$N=8$")])]
    row = {"sr": 0.5, "cr": 0.1, "mfct": 3.0, "arrival": 0.5, "arrival_safe": 0.25, "speed": 1.0, "wall_s": 1.0}
    stress._write_json({"method": "goal", "signature": {"agents": 8}, "maps": [row], "mean": row,
                        "std": {k: 0.0 for k in row}, "episode_wall_s": 1.0, "device": "cpu", "date": "d"},
                       os.path.join(tmp_path, "runs", stress.run_name("goal", cfg) + ".json"))
    res, stale = stress.load_results(str(tmp_path), ["goal"], [cfg], protocol="v1")
    assert set(res) == {"goal"} and stale == []
    res, stale = stress.load_results(str(tmp_path), ["goal"], [cfg], protocol="paper")
    assert res == {} and stale == ["goal__N8_rho0.5_vrand (protocol v1)"]
    md_path, tex_path = stress.write_tables(str(tmp_path), panels, ["goal"], protocol="v1")
    md = open(md_path).read()
    assert "protocol `v1`" in md and "50.0 / 50.0 / 25.0" in md
    assert "protocol v1" in open(tex_path).read()
    assert stress.StressConfig(protocol="paper").out_dir == os.path.join(stress.DEFAULT_OUT, "stress_paper")
    assert stress.StressConfig(protocol="v1").out_dir == os.path.join(stress.DEFAULT_OUT, "stress")
    assert stress.out_dir_for("D", "stress", protocol="paper") == "D"  # a folder given is used as is


def test_eval_table_prints_success_with_arrival():
    from panodp_mjx.studies import episode
    row = {"sr": 0.9, "cr": 0.1, "mfct": 5.0, "arrival": 0.5, "arrival_safe": 0.45, "speed": 1.0, "wall_s": 2.0}
    old = {k: v for k, v in row.items() if k != "arrival_safe"}  # a result from before the metric existed
    text = episode.format_table({"maps": [row, old], "mean": row, "std": {k: 0.0 for k in row}})
    lines = text.split("\n")
    assert "SR+arr %" in lines[0]
    assert lines[2].split()[5] == "45.0" and lines[3].split()[5] == "nan"
    from panodp_mjx.sim import metrics
    assert "arrival_safe" in metrics.METRIC_KEYS  # one list, used by episode.evaluate and stress
    assert episode.METRIC_KEYS is stress.METRIC_KEYS is metrics.METRIC_KEYS
