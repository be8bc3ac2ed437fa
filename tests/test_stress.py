"""Stress benchmark driver, table rendering, occlusion helpers and the veer measure (CPU, ~1 min)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from panodp_mjx import cli
from panodp_mjx.studies import occlusion, stress, tables
from panodp_mjx.config import ConfigError, EvalConfig, SceneConfig, SensorConfig

# ---------------------------------------------------------------------------------------------------------------
# Tables


def _res(sr, cr, mfct, std=0.0, maps=3):
    return {"mean": {"sr": sr, "cr": cr, "mfct": mfct}, "std": {"sr": std, "cr": std, "mfct": std},
            "maps": [{}] * maps}


PANEL = tables.Panel("(a) test", "(a) test", (tables.Column("c1", "N=1", "$N=1$"), tables.Column("c2", "N=2", "$N=2$")))


def test_rank_marks_directions_ties_and_missing():
    up = tables.rank_marks({"a": 0.9, "b": 0.8, "c": 0.7, "d": None}, higher_better=True, decimals=2)
    assert up == {"a": "best", "b": "second", "c": None, "d": None}
    down = tables.rank_marks({"a": 0.9, "b": 0.8, "c": 0.7}, higher_better=False, decimals=2)
    assert down == {"a": None, "b": "second", "c": "best"}
    # ties as displayed: 0.871 and 0.874 both print 0.87 -> both best; dense ranking: next value is second
    tie = tables.rank_marks({"a": 0.871, "b": 0.874, "c": 0.90, "e": 0.95}, higher_better=False, decimals=2)
    assert tie == {"a": "best", "b": "best", "c": "second", "e": None}
    tie2 = tables.rank_marks({"a": 0.5, "b": 0.9, "c": 0.9}, higher_better=True, decimals=1)
    assert tie2 == {"a": "second", "b": "best", "c": "best"}
    assert tables.rank_marks({"a": 1.0, "b": float("nan")}, True, 1) == {"a": "best", "b": None}
    assert tables.rank_marks({"a": None}, True, 1) == {"a": None}


def test_markdown_and_latex_mark_placement():
    res = {
        "panodp": {"c1": _res(0.90, 0.20, 30.0), "c2": _res(0.70, 0.50, 20.0)},
        "dcbf": {"c1": _res(0.80, 0.10, 30.0), "c2": _res(0.75, 0.40, 25.0)},
        "apf": {"c1": _res(0.50, 0.30, 10.0)},  # c2 missing
        "goal": {"c1": _res(0.99, 0.00, 99.0), "c2": _res(0.99, 0.00, 99.0)},  # reference: never ranked
    }
    methods = ["panodp", "dcbf", "apf", "dpd", "goal"]  # dpd: not run at all
    md = tables.render_markdown(res, [PANEL], methods=methods, reference=("goal",))
    rows = {ln.split(" | ")[0].lstrip("| "): ln.strip("| ").split(" | ")[1:] for ln in md.splitlines()
            if ln.startswith("| ") and not ln.startswith("| Method") and not ln.startswith("| ·")}
    # columns: c1 SR, c1 CR, c1 MFCT, c2 SR, c2 CR, c2 MFCT
    p, d, a, dpd, g = (rows[tables.METHOD_LABELS_MD[m]] for m in methods)
    assert p[0] == "**90.0** ± 0.0" and d[0] == "<ins>80.0</ins> ± 0.0" and a[0] == "50.0 ± 0.0"
    assert d[1].startswith("**0.10**") and p[1].startswith("<ins>0.20</ins>") and a[1] == "0.30 ± 0.00"
    assert p[2].startswith("**30.0**") and d[2].startswith("**30.0**") and a[2].startswith("<ins>10.0</ins>")
    assert d[3].startswith("**75.0**") and p[3].startswith("<ins>70.0</ins>") and a[3] == "–"
    assert dpd == ["–"] * 6
    assert all("**" not in c and "<ins>" not in c for c in g) and g[0].startswith("99.0")
    # one map -> no std
    md1 = tables.render_markdown({"dcbf": {"c1": _res(0.8, 0.1, 3.0, maps=1)}}, [PANEL])
    assert "| **80.0** | **0.10** | **3.0** | – |" in md1

    tex = tables.render_latex(res, [PANEL], methods=methods, reference=("goal",))
    lines = tex.splitlines()
    assert lines[0] == r"\begin{tabular}{l|ccc|ccc}"
    prow = next(ln for ln in lines if ln.startswith("PanoDP"))
    cells = [c.strip() for c in prow.rstrip(r" \\").split("&")]
    assert cells[1] == r"\textbf{90.0}{\tiny$\pm$0.0}" and cells[2].startswith(r"\underline{0.20}")
    grow = next(ln for ln in lines if ln.startswith("Goal"))
    assert r"\textbf" not in grow and r"\underline" not in grow
    assert next(ln for ln in lines if ln.startswith(r"DPD$^\dagger$")).count("--") == 6
    assert r"\multicolumn{7}{c}{\textbf{(a) test}} \\" in lines


def test_sr_arrival_and_timing_tables():
    res = {"dcbf": {"c1": {"mean": {"sr": 0.912, "arrival": 0.5, "arrival_safe": 0.456}, "episode_wall_s": 12.34}},
           "goal": {"c2": {"mean": {"sr": 0.0, "arrival": float("nan")}, "episode_wall_s": 3.0}}}
    md = tables.render_sr_arrival_markdown(res, PANEL.columns, methods=["dcbf", "goal", "apf"])
    rows = md.strip().split("\n")
    assert rows[0] == "| Method | N=1 | N=2 |"
    assert rows[2] == "| D-CBF | 91.2 / 50.0 / 45.6 | – |"
    assert rows[3] == "| Goal, no avoidance (ref.) | – | – |"  # a non-finite arrival is not printed as a number
    assert rows[4] == "| APF-CPP | – | – |"
    t = tables.render_timing_markdown(res, PANEL.columns, methods=["dcbf", "goal"]).strip().split("\n")
    assert t[2] == "| D-CBF | 12.3 | – |" and t[3] == "| Goal, no avoidance (ref.) | – | 3.0 |"


def test_first_violation_cause_table():
    rows = [{"n_first_drone": 1, "n_first_obstacle": 2, "n_first_floor": 5},
            {"n_first_drone": 0, "n_first_obstacle": 0, "n_first_floor": 0}]
    res = {"dcbf": {"c1": {"maps": rows}, "c2": {"maps": [{"sr": 1.0}]}},  # c2: a file from before the record
           "goal": {"c1": {"maps": [{"n_first_drone": 0, "n_first_obstacle": 0, "n_first_floor": 0}]}}}
    md = tables.render_cause_markdown(res, PANEL.columns, methods=["dcbf", "goal"]).strip().split("\n")
    assert md[2] == "| D-CBF | 12 / 25 / 62 | – |"  # 1, 2, 5 of 8 first violations
    assert md[3] == "| Goal, no avoidance (ref.) | – | – |"  # nobody violated


def test_latex_panels_of_different_widths_pad():
    p2 = tables.Panel("(b)", "(b)", (tables.Column("c1", "x", "x"),))
    tex = tables.render_latex({"dcbf": {"c1": _res(0.8, 0.1, 3.0)}}, [PANEL, p2])
    for ln in tex.splitlines():
        if ln.endswith(r"\\") and not ln.startswith(r"\multicolumn"):
            assert ln.count("&") == 6 or r"\multicolumn{3}" in ln, ln


def test_paper_panels_cover_the_sweeps():
    panels = stress.paper_panels()
    cfgs = {pid: [c.key for c in cs] for pid, _, cs in panels}
    assert cfgs["a"] == ["N64_rho1_vrand", "N128_rho1_vrand", "N256_rho1_vrand", "N512_rho1_vrand"]
    assert cfgs["b"] == ["N256_rho0.5_vrand", "N256_rho1_vrand", "N256_rho1.5_vrand", "N256_rho2_vrand"]
    assert cfgs["c"] == ["N256_rho1_v0.75", "N256_rho1_v1.5", "N256_rho1_v2.25", "N256_rho1_v3"]
    assert len(stress.unique_configs(panels)) == 11  # (a) N=256 is (b) rho=1


def test_paper_table_has_every_sweep_cell_and_the_comparison_arithmetic():
    from panodp_mjx.studies import paper_table
    keys = [c.key for c in stress.unique_configs(stress.paper_panels())]
    assert sorted(paper_table.PAPER_STRESS) == sorted(keys)
    assert all(sorted(row) == sorted(stress.PAPER_METHODS) for row in paper_table.PAPER_STRESS.values())
    # spot checks against the paper's text (Sec. stress test): PanoDP 87.2 % at N = 512, D-CBF 84.4 %, DPD† 62.2 %
    assert paper_table.paper_cell("N512_rho1_vrand", "panodp") == {"sr": 87.2, "cr": 0.88, "mfct": 48.6}
    assert paper_table.paper_cell("N512_rho1_vrand", "dcbf")["sr"] == 84.4
    assert paper_table.paper_cell("N256_rho1_v3", "dpd")["sr"] == 44.5
    assert paper_table.paper_cell("N64_rho1_vrand", "dwa_tuned") == paper_table.paper_cell("N64_rho1_vrand", "dwa")
    assert paper_table.paper_cell("N64_rho1_vrand", "goal") is None
    results = {"dwa": {"N64_rho1_vrand": {"mean": {"sr": 0.651, "cr": 0.55, "mfct": 13.4}},
                       "N128_rho1_vrand": {"mean": {"sr": 0.495, "cr": 0.93, "mfct": float("nan")}}},
               "goal": {"N64_rho1_vrand": {"mean": {"sr": 0.1, "cr": 2.0, "mfct": 8.0}}}}
    d = paper_table.row_differences(results["dwa"], "dwa", ["N64_rho1_vrand", "N128_rho1_vrand"])
    assert d["sr"] == pytest.approx((abs(65.1 - 62.0) + abs(49.5 - 60.2)) / 2)
    assert d["cr"] == pytest.approx((0.10 + 0.20) / 2) and d["mfct"] == pytest.approx(13.4 - 3.9)  # NaN left out
    md = paper_table.render_comparison_markdown(results, ["dwa", "goal", "apf"], ["N64_rho1_vrand", "N128_rho1_vrand"])
    assert "| DWA | 65.1 | 62.0 | 0.55 | 0.65 | 13.4 | 3.9 |" in md and "| DWA | 49.5 | 60.2 | 0.93 | 0.73 | – | 5.9 |" in md
    assert "| Goal, no avoidance (ref.) | 10.0 | – |" in md and "APF" not in md
    assert "| DWA | 6.9 | 0.15 | 9.5 | 2 |" in md and "| Goal, no avoidance (ref.) | – | – | – | 0 |" in md


# ---------------------------------------------------------------------------------------------------------------
# Identical maps


def _obstacle_arrays(world):
    ids = world.info.obstacle_geom
    m = world.model
    return np.asarray(m.geom_pos[ids]), np.asarray(m.geom_size[ids]), np.asarray(m.geom_type[ids])


def test_same_seed_same_map_for_every_method():
    from panodp_mjx.sim import scene
    a = _obstacle_arrays(scene.circle_swap(SceneConfig(n_agents=64, density=1.0, seed=1)))
    b = _obstacle_arrays(scene.circle_swap(SceneConfig(n_agents=64, density=1.0, seed=1)))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _obstacle_arrays(scene.circle_swap(SceneConfig(n_agents=64, density=1.0, seed=2)))
    assert a[0].shape != c[0].shape or not np.array_equal(a[0], c[0])


# ---------------------------------------------------------------------------------------------------------------
# Sweep driver: writes JSON + tables, resumes


@pytest.mark.slow  # a whole quick sweep, written and resumed: end to end
def test_quick_sweep_writes_and_resumes(tmp_path):
    cfg = stress.RunConfig(8, 0.5, None)
    panels = [stress._panel("a", "(a) tiny", "(a) tiny", [(cfg, "N=8", "$N=8$")])]
    methods = ["goal", "apf", "no_such_method"]
    ev = EvalConfig(episode_s=0.5)
    out = str(tmp_path)
    logs = []
    s1 = stress.run_sweep(panels, methods, out, maps=1, ev=ev, progress=False, log=logs.append)
    assert sorted(s1["ran"]) == ["apf__N8_rho0.5_vrand", "goal__N8_rho0.5_vrand"]
    assert "no_such_method" in s1["skipped"] and not s1["failed"]
    runs = {}
    for m in ("goal", "apf"):
        with open(os.path.join(out, "runs", f"{m}__N8_rho0.5_vrand.json")) as f:
            runs[m] = json.load(f)
        r = runs[m]
        assert set(r["mean"]) >= {"sr", "cr", "mfct", "arrival_safe"} and len(r["maps"]) == 1
        assert 0.0 <= r["mean"]["arrival_safe"] <= min(r["mean"]["sr"], r["mean"]["arrival"]) + 1e-9
        assert r["protocol"] == "paper" and r["signature"]["protocol"] == "paper"
        assert r["wall_s"] > 0 and r["episode_wall_s"] > 0 and r["device"]
    assert runs["goal"]["maps"][0]["seed"] == runs["apf"]["maps"][0]["seed"] == 0  # same map for both
    md = open(os.path.join(out, "stress_table.md")).read()
    tex = open(os.path.join(out, "stress_table.tex")).read()
    assert "APF-CPP" in md and "Goal" in md and "no_such_method" in md and r"\begin{tabular}" in tex
    assert "**" in md and r"\textbf" in tex
    cmp = open(os.path.join(out, "paper_comparison.md")).read()
    assert "protocol `paper`" in cmp and "| APF-CPP |" in cmp and "Mean |ours − paper| per row" in cmp
    # second call: nothing recomputed
    s2 = stress.run_sweep(panels, methods, out, maps=1, ev=ev, progress=False, log=logs.append)
    assert s2["ran"] == [] and sorted(s2["already_done"]) == sorted(s1["ran"])
    # run_one on its own also loads the finished run instead of recomputing it
    assert stress.run_one("goal", cfg, out, maps=1, ev=EvalConfig(episode_s=0.5), log=logs.append)[1] is False
    # a later run of another subset keeps the rows already in the folder's tables (paper order)
    assert stress.table_methods(out, ["goal"], [cfg]) == ["apf", "goal"]
    stress.run_sweep(panels, ["goal"], out, maps=1, ev=ev, progress=False, log=logs.append)
    md = open(os.path.join(out, "stress_table.md")).read()
    assert "APF-CPP" in md and "Goal" in md


def test_configs_filter_and_policy_signature(tmp_path):
    assert stress.StressConfig().configs is None
    parse = cli.build_parser().parse_args
    only = cli.stress_config(parse(["bench", "stress", "--configs", "N64_rho1_vrand, N256_rho1_v3"]))
    assert only.configs == ("N64_rho1_vrand", "N256_rho1_v3")
    with pytest.raises(ConfigError, match=r"StressConfig.configs: unknown configuration\(s\) \['N65_rho1_vrand'\]"):
        stress.StressConfig(configs=("N64_rho1_vrand", "N65_rho1_vrand"))
    with pytest.raises(ConfigError, match="N256_rho1_v3.. of the quick panels"):  # quick: the quick panels' keys
        stress.StressConfig(quick=True, configs=("N256_rho1_v3",))
    # only the named configuration runs
    a, b = stress.RunConfig(8, 0.5, None), stress.RunConfig(8, 1.0, None)
    tiny = [stress._panel("a", "(a) tiny", "(a) tiny", [(a, "x", "x"), (b, "y", "y")])]
    s = stress.run_sweep(tiny, ["goal"], str(tmp_path), maps=1, ev=EvalConfig(episode_s=0.5), progress=False,
                         log=lambda _: None, only=[b.key])
    assert s["ran"] == ["goal__N8_rho1_vrand"]
    # learned methods carry their weights' digest; a different checkpoint gives a different one
    assert stress.policy_digest("goal") is None
    shipped = stress.policy_digest("panodp")
    assert shipped is not None and len(shipped) == 12
    other = tmp_path / "pol"
    other.mkdir()
    (other / "params.msgpack").write_bytes(b"not the shipped weights")
    assert stress.policy_digest("panodp", {"checkpoint": str(other)}) not in (None, shipped)


def _parse(*argv):
    return cli.build_parser().parse_args(list(argv))


def test_stress_flags_map_onto_the_config_as_the_old_options_did():
    cfg = cli.stress_config(_parse("bench", "stress", "--quick", "--methods", "goal"))
    assert cfg == stress.StressConfig(quick=True, methods=("goal",))
    # the quick defaults the old `stress_main` applied: one map, 15 s episodes, the quick panels and folder
    assert (cfg.n_maps, cfg.episode_length_s, cfg.method_names) == (1, stress.QUICK_EPISODE_S, ("goal",))
    assert [c.key for c in stress.unique_configs(cfg.panel_set())] == ["N64_rho1_vrand", "N64_rho2_vrand", "N64_rho1_v3"]
    assert cfg.out_dir == os.path.join("eval/results", "stress_paper_quick")
    full = cli.stress_config(_parse("bench", "stress"))
    assert full == stress.StressConfig() and (full.n_maps, full.episode_length_s) == (3, None)
    assert full.method_names == stress.ALL_METHODS and full.out_dir == os.path.join("eval/results", "stress_paper")
    argv = ["--out", "D", "--methods", "dcbf,apf", "--maps", "2", "--seed", "5", "--episode-s", "60", "--shard",
            "1/4", "--configs", "N64_rho1_vrand", "--protocol", "paper", "--panodp-checkpoint", "runs/x/policy",
            "--episode-progress", "--tables-only", "--quiet"]
    assert cli.stress_config(_parse("bench", "stress", *argv)) == stress.StressConfig(
        out="D", methods=("dcbf", "apf"), maps=2, seed=5, episode_s=60.0, shard=(1, 4), configs=("N64_rho1_vrand",),
        protocol="paper", panodp_checkpoint="runs/x/policy", episode_progress=True, tables_only=True, quiet=True)
    assert stress.checkpoint_kwargs(cli.stress_config(_parse("bench", "stress", *argv))) == {
        "panodp": {"checkpoint": "runs/x/policy"}}


def test_stress_set_and_config_file_reach_the_config_and_flags_win(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("maps: 2\nmethods: [goal, orca]\nepisode_s: 30\n")
    cfg = cli.stress_config(_parse("bench", "stress", "--config", str(path), "--set", "shard=[1, 2]",
                                   "--set", "maps=4", "--quick"))
    assert cfg == stress.StressConfig(quick=True, maps=4, methods=("goal", "orca"), episode_s=30.0, shard=(1, 2))
    assert cli.stress_config(_parse("bench", "stress", "--set", "maps=4", "--maps", "3")).maps == 3


@pytest.mark.parametrize("argv, message", [
    (["bench", "stress", "--set", "mapz=2"], r"StressConfig: unknown key\(s\) \['mapz'\]; allowed: \['configs'"),
    (["bench", "stress", "--set", "maps=0"], r"StressConfig.maps: must be an integer >= 1 or null, got 0"),
    (["bench", "stress", "--set", "maps=two"], r"StressConfig.maps: expected int, got 'two'"),
    (["bench", "stress", "--methods", "goal,bogus"], r"StressConfig.methods: unknown controller\(s\) \['bogus'\]"),
    (["bench", "stress", "--set", "protocol=v2"], r"StressConfig.protocol: unknown protocol 'v2'; allowed: v1, paper"),
    (["bench", "stress", "--set", "shard=[2, 2]"], r"StressConfig.shard: must be \[K, N\] with 0 <= K < N"),
    (["bench", "occlusion", "--set", "horizont=3"], r"OcclusionConfig: unknown key\(s\) \['horizont'\]"),
    (["bench", "occlusion", "--set", "drones=0"], r"OcclusionConfig.drones: must be an integer >= 1 or null, got 0"),
    (["bench", "occlusion", "--methods", "panodp,nope"],
     r"OcclusionConfig.methods: unknown controller\(s\) \['nope'\]"),
])
def test_bad_study_options_are_refused_by_field_before_any_work(argv, message, monkeypatch, tmp_path, capsys):
    def no_work(cfg):
        raise AssertionError("the study ran")
    monkeypatch.setattr(stress, "run", no_work)
    monkeypatch.setattr(occlusion, "run", no_work)
    assert cli.main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"panodp bench {argv[1]}: error: ") and err.count("\n") == 1
    import re
    assert re.search(message, err), err
    assert not (tmp_path / "o").exists()


def test_tables_only_without_run_files_says_so(tmp_path, capsys):
    assert cli.main(["bench", "stress", "--tables-only", "--quiet", "--out", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "StressConfig.tables_only: " in err and "holds no run files to make tables from" in err, err


def test_occlusion_flags_map_onto_the_config_and_its_size():
    cfg = cli.occlusion_config(_parse("bench", "occlusion", "--quick"))
    assert cfg == occlusion.OcclusionConfig(quick=True) and cfg.size() == occlusion.QUICK_SIZE
    assert cfg.out_dir == os.path.join("eval/results", "occlusion_quick") and cfg.method_names == ("panodp",)
    assert cli.occlusion_config(_parse("bench", "occlusion")).size() == occlusion.OcclusionSize()
    cfg = cli.occlusion_config(_parse("bench", "occlusion", "--methods", "goal,orca", "--seeds", "2", "--drones", "64",
                                      "--horizon", "165", "--world-batch", "4", "--seed", "3", "--out", "D",
                                      "--set", "dpd_checkpoint=p", "--tables-only", "--quiet"))
    assert cfg == occlusion.OcclusionConfig(methods=("goal", "orca"), seeds=2, drones=64, horizon=165, world_batch=4,
                                            seed=3, out="D", dpd_checkpoint="p", tables_only=True, quiet=True)
    size = cfg.size()
    assert (size.seeds, size.n_drones, size.horizon, size.world_batch, size.first_seed) == (2, 64, 165, 4, 3)
    assert cfg.out_dir == "D" and stress.checkpoint_kwargs(cfg) == {"dpd": {"checkpoint": "p"}}
    assert cfg.mode_names == occlusion.MODES
    cfg = cli.occlusion_config(_parse("bench", "occlusion", "--modes", "multi"))
    assert cfg.modes == ("multi",) and cfg.mode_names == ("multi",)


@pytest.mark.parametrize("modes", [("multi", "both"), ("single", "single"), (), "multi"])
def test_occlusion_refuses_unknown_or_repeated_modes_by_name(modes):
    with pytest.raises(ValueError, match=r"OcclusionConfig\.modes: must be a non-empty list of distinct modes from "
                                         r"multi, single"):
        occlusion.OcclusionConfig(modes=modes)


def test_each_study_has_its_own_options(capsys):
    for argv in (["bench", "occlusion", "--maps", "2"], ["bench", "stress", "--drones", "8"],
                 ["bench", "occlusion", "--protocol", "paper"]):
        with pytest.raises(SystemExit):
            _parse(*argv)
        assert "unrecognized arguments" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------------------
# Occlusion helpers and the veer measure


def test_camera_conditions_names():
    conds = occlusion.camera_conditions(SensorConfig())
    assert conds == [("none", ()), ("front", (0,)), ("left", (1,)), ("back", (2,)), ("right", (3,))]
    assert occlusion.camera_conditions(None) == [("none", ())]


def _head_on(side: float, dz: float = 0.0, t: int = 61, offset0: float = 0.0):
    """Drone 0 flies +x from x=-10, drone 1 flies -x from x=+10 (2 m/s); near the middle each swerves by `side`
    to its own right (side > 0) or left (side < 0); drone 1 is `dz` higher."""
    ts = np.arange(t) * 0.1
    x0 = -10 + 2 * ts
    bump = np.exp(-((x0 / 2.5) ** 2))  # lateral swerve peaked where they meet (x = 0)
    p0 = np.stack([x0, offset0 - side * bump, np.full(t, 2.0)], -1)  # drone 0's right is -y
    p1 = np.stack([-x0, +side * bump, np.full(t, 2.0 + dz)], -1)  # drone 1 (flying -x): right is +y
    pos = np.stack([p0, p1], 1)
    vel = np.gradient(pos, 0.1, axis=0)
    return pos, vel, np.ones((t, 2), bool)


def test_veer_right_left_vertical_and_not_head_on():
    e = occlusion.head_on_encounters(*_head_on(+0.5))
    assert list(e["side"]) == ["right"] and e["s"][0] == pytest.approx(1.0, abs=0.05)
    e = occlusion.head_on_encounters(*_head_on(-0.5))
    assert list(e["side"]) == ["left"] and e["s"][0] == pytest.approx(-1.0, abs=0.05)
    e = occlusion.head_on_encounters(*_head_on(+0.2, dz=1.0))
    assert list(e["side"]) == ["vertical"]
    # parallel flight (same direction) is not an encounter
    pos, vel, valid = _head_on(0.0)
    pos[:, 1] = pos[:, 0] + np.array([0.0, 1.0, 0.0])
    vel[:, 1] = vel[:, 0]
    assert occlusion.head_on_encounters(pos, vel, valid)["side"].size == 0
    # offset far larger than max_pred_miss_m: not head-on
    pos, vel, valid = _head_on(0.0, offset0=3.0)
    assert occlusion.head_on_encounters(pos, vel, valid)["side"].size == 0
    # one drone frozen before they are abreast: unresolved
    pos, vel, valid = _head_on(+0.5)
    valid[40:, 1] = False
    e = occlusion.head_on_encounters(pos, vel, valid)
    assert list(e["side"]) == ["unresolved"]
    summ = occlusion.veer_summary([occlusion.head_on_encounters(*_head_on(+0.5)),
                                   occlusion.head_on_encounters(*_head_on(+0.4)),
                                   occlusion.head_on_encounters(*_head_on(-0.5)), e])
    assert (summ["n_right"], summ["n_left"], summ["n_unresolved"], summ["n_head_on"]) == (2, 1, 1, 4)
    assert summ["right_fraction"] == pytest.approx(2 / 3)
    assert summ["p_value_vs_half"] == pytest.approx(1.0)
    assert occlusion.binomial_two_sided_p(10, 10) == pytest.approx(2 / 1024)


def test_binomial_p_is_exact_beyond_the_float_range_of_2_to_the_n():
    from fractions import Fraction
    n = 2000  # 2.0 ** 2000 overflows a float: 1024 drones per seed give ~2000 lateral passes
    for k in (1000, 1040, 1100, 1200):
        pk = math.comb(n, k)
        exact = Fraction(sum(c for c in (math.comb(n, x) for x in range(n + 1)) if c <= pk), 2 ** n)
        assert occlusion.binomial_two_sided_p(k, n) == pytest.approx(float(exact), rel=1e-9, abs=1e-300)
    assert occlusion.binomial_two_sided_p(1000, 2000) == pytest.approx(1.0)


def test_world_level_pass_side_statistics_count_worlds_not_passes():
    world = lambda r, l: {"side": np.array(["right"] * r + ["left"] * l + ["vertical"], dtype=object),
                          "s": np.r_[np.full(r, 1.0), np.full(l, -1.0), np.nan], "s_pred": np.zeros(r + l + 1)}
    # one world with 20 right-hand passes, two with one left-hand pass each: 20 / 22 passes, but 1 world of 3
    v = occlusion.veer_summary([world(20, 0), world(0, 1), world(0, 1), world(0, 0)])
    assert (v["n_right"], v["n_left"], v["n_vertical"]) == (20, 2, 4)
    assert v["p_value_vs_half"] < 1e-3  # as if the passes were independent
    assert (v["n_worlds_lateral"], v["n_worlds_more_right"], v["n_worlds_more_left"]) == (3, 1, 2)
    assert v["p_value_worlds"] == 1.0
    lo, hi = v["right_ci95_worlds"]
    assert lo < 0.5 < hi and hi - lo > 2 * (v["right_ci95"][1] - v["right_ci95"][0])
    # many worlds each with the same 3:1 split: the world-level interval is about as narrow as the pass-level one
    v = occlusion.veer_summary([world(3, 1)] * 200)
    lo, hi = v["right_ci95_worlds"]
    assert lo == pytest.approx(0.75, abs=1e-9) and hi == pytest.approx(0.75, abs=1e-9)  # no spread between worlds
    assert v["n_worlds_more_right"] == 200 and v["p_value_worlds"] < 1e-50
    assert np.isnan(occlusion.veer_summary([world(0, 0)])["right_ci95_worlds"][0])


@pytest.mark.slow  # single-drone layouts flown: end to end
def test_single_drone_layouts_split_worlds():
    import jax
    from panodp_mjx.sim import train_worlds
    t = train_worlds.train_template(n_drones=8, max_obstacles=6)
    cfg = SceneConfig(layout="train", train_group_size=(8, 8))
    tw = train_worlds.sample_train_worlds(jax.random.PRNGKey(0), t.info, 3, cfg)
    one = occlusion.single_drone_layouts(tw)
    assert one.body_pos.shape == (24, 1, 3) and one.obstacle_pos.shape == (24, 6, 3)
    np.testing.assert_array_equal(np.asarray(one.body_pos[9, 0]), np.asarray(tw.body_pos[1, 1]))
    np.testing.assert_array_equal(np.asarray(one.obstacle_pos[9]), np.asarray(tw.obstacle_pos[1]))
    assert float(one.max_speed[9]) == float(tw.max_speed[1])
    m = occlusion.mirror_y(tw, np.array([True, False, True]))
    np.testing.assert_allclose(np.asarray(m.body_pos[0, :, 1]), -np.asarray(tw.body_pos[0, :, 1]))
    np.testing.assert_allclose(np.asarray(m.obstacle_pos[2, :, 1]), -np.asarray(tw.obstacle_pos[2, :, 1]))
    np.testing.assert_array_equal(np.asarray(m.goal_w[1]), np.asarray(tw.goal_w[1]))
    np.testing.assert_array_equal(np.asarray(m.body_pos[0, :, [0, 2]]), np.asarray(tw.body_pos[0, :, [0, 2]]))


def test_occlusion_report_and_plot(tmp_path):
    veer = occlusion.veer_summary([occlusion.head_on_encounters(*_head_on(+0.5)),
                                   occlusion.head_on_encounters(*_head_on(-0.5))])
    r = lambda sr, v=None: {"sr_mean": sr, "sr_std": 0.01, "arrival_mean": 0.5, **({"veer": v} if v else {})}
    summary = {"config": {"seeds": 2, "n_drones": 16, "drones_per_world": 8, "horizon": 45}, "device": "cpu",
               "date": "2026-12-14", "skipped": {"dpd": "no policy"},
               "results": {"panodp": {"multi": {"none": r(0.9, veer), "right": r(0.7, veer)},
                                      "single": {"none": r(0.95), "right": r(0.94)}}}}
    md = occlusion.render_markdown(summary)
    assert "| multi | right | 70.0 ± 1.0 | -20.0 |" in md and "`dpd` not run" in md
    assert "0.50 [" in md  # one right, one left pass
    path = occlusion.plot(summary, str(tmp_path / "occ.png"))
    assert os.path.getsize(path) > 1000


def test_tables_leave_out_runs_of_another_policy(tmp_path):
    cfg = stress.RunConfig(8, 0.5, None)
    panels = [stress._panel("a", "(a) tiny", "(a) tiny", [(cfg, "N=8", "$N=8$")])]
    pol = tmp_path / "pol"
    pol.mkdir()
    (pol / "params.msgpack").write_bytes(b"weights A")
    kw = {"panodp": {"checkpoint": str(pol)}}
    row = {"sr": 0.5, "cr": 0.1, "mfct": 3.0, "arrival": 0.5, "speed": 1.0, "wall_s": 1.0}

    def run_file(method, digest):
        sig = {"protocol": "paper", **({"policy": digest} if digest else {})}
        stress._write_json({"method": method, "signature": sig, "maps": [row], "mean": row,
                            "std": {k: 0.0 for k in row}, "episode_wall_s": 1.0, "device": "cpu", "date": "d"},
                           os.path.join(tmp_path, "runs", stress.run_name(method, cfg) + ".json"))

    run_file("goal", None)
    run_file("panodp", stress.policy_digest("panodp", kw["panodp"]))
    res, stale = stress.load_results(str(tmp_path), ["panodp", "goal"], [cfg], kw)
    assert set(res) == {"panodp", "goal"} and stale == []
    (pol / "params.msgpack").write_bytes(b"weights B")  # a new policy: the panodp file is now another policy's
    res, stale = stress.load_results(str(tmp_path), ["panodp", "goal"], [cfg], kw)
    assert set(res) == {"goal"} and stale == ["panodp__N8_rho0.5_vrand"]
    md_path, _ = stress.write_tables(str(tmp_path), panels, ["panodp", "goal"], controller_kwargs=kw)
    md = open(md_path).read()
    assert "Left out: 1 run file(s)" in md and "panodp__N8_rho0.5_vrand" in md


def test_tables_name_the_scene_seeds_of_the_run_files(tmp_path):
    cfg = stress.RunConfig(8, 0.5, None)
    panels = [stress._panel("a", "(a) tiny", "(a) tiny", [(cfg, "N=8", "$N=8$")])]
    rows = [{"sr": 0.5, "cr": 0.1, "mfct": 3.0, "arrival": 0.5, "speed": 1.0, "wall_s": 1.0, "seed": s}
            for s in (1, 2)]  # a run of --seed 1 --maps 2
    stress._write_json({"method": "goal", "signature": {"protocol": "paper"}, "maps": rows, "mean": rows[0],
                        "std": {k: 0.0 for k in rows[0]}, "episode_wall_s": 1.0, "device": "cpu", "date": "d"},
                       os.path.join(tmp_path, "runs", stress.run_name("goal", cfg) + ".json"))
    md_path, _ = stress.write_tables(str(tmp_path), panels, ["goal"])
    assert "maps per configuration: 2 (scene seeds 1, 2;" in open(md_path).read()


def test_occlusion_reruns_a_learned_method_when_its_weights_change(tmp_path, monkeypatch):
    from panodp_mjx.controllers import make
    calls = []

    def fake_condition(ctrl, mode, cams, cfg, veer, progress=None):
        calls.append(mode)
        return {"sr_mean": 0.5, "sr_std": 0.0, "arrival_mean": 0.5, "wall_s": 0.0}

    monkeypatch.setattr(occlusion, "run_condition", fake_condition)
    pol = {}
    for name in ("a", "b"):
        pol[name] = tmp_path / name
        pol[name].mkdir()
        (pol[name] / "params.msgpack").write_bytes(name.encode())
    out = str(tmp_path / "occ")
    study = lambda p: occlusion.run_study(["panodp"], out, controllers={"panodp": make("goal")},
                                          controller_kwargs={"panodp": {"checkpoint": str(p)}},
                                          progress=False, log=lambda _: None)
    study(pol["a"])
    assert calls == ["multi", "single"]  # a camera-less stand-in: only the 'none' condition, both modes
    study(pol["a"])
    assert len(calls) == 2  # same weights: the run files are reused
    only = occlusion.run_study(["panodp"], out, controllers={"panodp": make("goal")}, progress=False,
                               controller_kwargs={"panodp": {"checkpoint": str(pol["b"])}}, log=lambda _: None,
                               tables_only=True)
    assert len(calls) == 2 and only["results"] == {}  # tables only: nothing computed, b's runs are not on disk
    study(pol["b"])
    assert len(calls) == 4  # other weights: both runs again
    only = occlusion.run_study(["panodp"], out, controllers={"panodp": make("goal")}, progress=False,
                               controller_kwargs={"panodp": {"checkpoint": str(pol["b"])}}, log=lambda _: None,
                               tables_only=True)
    assert len(calls) == 4 and set(only["results"]["panodp"]) == {"multi", "single"}
    assert os.path.isfile(os.path.join(out, "occlusion.md"))
    only = occlusion.run_study(["panodp"], out, controllers={"panodp": make("goal")}, progress=False,
                               controller_kwargs={"panodp": {"checkpoint": str(pol["b"])}}, log=lambda _: None,
                               modes=("multi",))
    assert len(calls) == 4 and set(only["results"]["panodp"]) == {"multi"}  # one mode: only its (present) runs
    os.remove(os.path.join(out, "runs", "panodp__single__none.json"))
    occlusion.run_study(["panodp"], out, controllers={"panodp": make("goal")}, progress=False,
                        controller_kwargs={"panodp": {"checkpoint": str(pol["b"])}}, log=lambda _: None,
                        modes=("single",))
    assert calls[4:] == ["single"]  # only the asked mode's missing run


def test_an_interrupted_cpu_run_keeps_its_finished_maps(tmp_path, monkeypatch):
    from panodp_mjx.studies import episode
    cfg = stress.RunConfig(8, 0.5, None)
    ev = EvalConfig(episode_s=0.5)
    real, calls = episode.evaluate, []

    def dies_on_second_map(*a, **k):
        calls.append((k["seed"], k["maps"]))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(episode, "evaluate", dies_on_second_map)
    with pytest.raises(KeyboardInterrupt):
        stress.run_one("goal", cfg, str(tmp_path), maps=3, ev=ev, log=lambda _: None)
    assert calls == [(0, 1), (1, 1)]  # on the CPU one map per call
    part = sorted(os.listdir(tmp_path / "runs" / "partial"))
    assert part == ["goal__N8_rho0.5_vrand__map0.json"]
    calls.clear()
    monkeypatch.setattr(episode, "evaluate", lambda *a, **k: calls.append((k["seed"], k["maps"])) or real(*a, **k))
    r, ran = stress.run_one("goal", cfg, str(tmp_path), maps=3, ev=ev, log=lambda _: None)
    assert ran and calls == [(1, 1), (2, 1)] and [m["seed"] for m in r["maps"]] == [0, 1, 2]


# ---------------------------------------------------------------------------------------------------------------
# Tuned reference rows, planner digests, success with arrival in the LaTeX, panel (d)


def _run_file(out, method, cfg, row, sig_extra=None):
    sig = {"agents": cfg.n_agents, "protocol": "paper", **(sig_extra or {})}
    stress._write_json({"method": method, "signature": sig, "maps": [row], "mean": row, "std": {k: 0.0 for k in row},
                        "episode_wall_s": 1.0, "device": "cpu", "date": "d"},
                       os.path.join(out, "runs", stress.run_name(method, cfg) + ".json"))


def test_tuned_rows_planner_digest_and_arrival_tables(tmp_path):
    cfg = stress.RunConfig(8, 0.5, None)
    panels = [stress._panel("a", "(a) tiny", "(a) tiny", [(cfg, "N=8", "$N=8$")])]
    row = {"sr": 0.5, "cr": 0.1, "mfct": 3.0, "arrival": 0.5, "arrival_safe": 0.25, "speed": 1.0, "wall_s": 1.0}
    best = {**row, "sr": 0.99, "arrival_safe": 0.98}
    out = str(tmp_path)
    assert stress.planner_digest("dcbf") != stress.planner_digest("dcbf_tuned")
    assert stress.planner_digest("goal") is None and stress.planner_digest("panodp") is None
    assert stress.planner_params("dcbf_tuned")["alpha2"] == 3.0 and stress.planner_params("dcbf")["alpha2"] == 1.0
    _run_file(out, "dcbf", cfg, row)  # written before the freeze: no planner digest
    _run_file(out, "dwa", cfg, row, {"planner": stress.planner_digest("dwa")})
    _run_file(out, "dcbf_tuned", cfg, best, {"planner": stress.planner_digest("dcbf_tuned")})
    res, stale = stress.load_results(out, ["dcbf", "dwa", "dcbf_tuned"], [cfg])
    assert set(res) == {"dwa", "dcbf_tuned"} and stale == ["dcbf__N8_rho0.5_vrand (other planner parameters)"]
    assert set(stress.TUNED_METHODS) <= set(stress.REFERENCE_METHODS) <= set(stress.ALL_METHODS)
    md_path, tex_path = stress.write_tables(out, panels, ["dcbf", "dwa", "dcbf_tuned"])
    md, tex = open(md_path).read(), open(tex_path).read()
    assert "other planner parameters" in md and "D-CBF tuned (ref.)" in md
    # the tuned row has the best numbers but is a reference row: never bold; DWA is the only ranked row
    tuned_md = [ln for ln in md.splitlines() if ln.startswith("| D-CBF tuned")]
    assert tuned_md and all("**" not in ln for ln in tuned_md) and "| DWA | **50.0** |" in md
    # success with arrival in both files: a ranked three-panel block of its own
    assert "SR+arr (%) ↑" in md and "**25.0**" in md and r"SR+arr($\%$)$\uparrow$" in tex
    tex_arr = tex[tex.index("% Success with arrival"):]
    assert r"\begin{tabular}{l|c}" in tex_arr and r"DWA & \textbf{25.0} \\" in tex_arr
    assert next(ln for ln in tex_arr.splitlines() if ln.startswith("D-CBF tuned")) == r"D-CBF tuned (ref.) & 98.0 \\"


def test_dynamic_panel_is_extra_and_selectable():
    abc = stress.select_panels()
    assert [p for p, _, _ in abc] == ["a", "b", "c"]
    assert [[c.key for c in cs] for _, _, cs in abc] == [[c.key for c in cs] for _, _, cs in stress.paper_panels()]
    d = stress.select_panels(["d"])
    assert [c.key for c in d[0][2]] == ["N256_rho1_vrand_dyn0.25", "N256_rho1_vrand_dyn0.5"]
    assert all(c.n_agents == 256 and c.density == 1.0 and c.speed is None for c in d[0][2])
    assert [c.key for c in stress.select_panels(["d"], quick=True)[0][2]] == ["N64_rho1_vrand_dyn0.25"]
    every = stress.select_panels(["a", "b", "c", "d"])
    assert len(stress.unique_configs(every)) == 13 and stress.file_suffix(every) == "_abcd"
    assert stress.file_suffix(abc) == "" and stress.file_suffix(d) == "_d"
    with pytest.raises(ValueError, match="'e'"):
        stress.select_panels(["a", "e"])
    # the option: StressConfig.panels, the flag --panels and --set panels=[...]; refused by field name
    assert cli.stress_config(_parse("bench", "stress", "--panels", "d")).panels == ("d",)
    cfg = cli.stress_config(_parse("bench", "stress", "--set", "panels=[a,b,c,d]"))
    assert cfg.panels == ("a", "b", "c", "d") and stress.file_suffix(cfg.panel_set()) == "_abcd"
    assert stress.StressConfig().panel_set() == abc and stress.StressConfig(quick=True, panels=("d",)).panel_set() == \
        stress.select_panels(["d"], quick=True)
    assert stress.StressConfig(panels=("d",), configs=("N256_rho1_vrand_dyn0.5",)).configs  # panel (d)'s keys
    for bad, why in ((("a", "e"), r"StressConfig.panels: unknown panel\(s\) \['e'\]; allowed: a, b, c, d"),
                     ((), "StressConfig.panels: must be a non-empty list of panel ids"),
                     (("a", "a"), "StressConfig.panels: a panel is given twice")):
        with pytest.raises(ConfigError, match=why):
            stress.StressConfig(panels=bad)
    # a static configuration keeps its key and signature; a moving one names its fraction in both
    static, moving = stress.RunConfig(64, 1.0), stress.RunConfig(64, 1.0, None, 0.25)
    assert static.key == "N64_rho1_vrand" and moving.key == "N64_rho1_vrand_dyn0.25"
    from panodp_mjx.config import DynamicsConfig
    ev, dyn = EvalConfig(), DynamicsConfig()
    assert not {"dynamic_fraction", "cr_events"} & set(stress._signature(static, 1, 0, ev, dyn))
    assert stress._signature(moving, 1, 0, ev, dyn)["dynamic_fraction"] == 0.25
    # moving cells record CR's event rule: a file from before it (re-hits of frozen drones counted) is stale
    assert stress._signature(moving, 1, 0, ev, dyn)["cr_events"] == stress.CR_EVENTS
    old = {k: v for k, v in stress._signature(moving, 1, 0, ev, dyn).items() if k != "cr_events"}
    assert not stress.signature_matches(old, stress._signature(moving, 1, 0, ev, dyn))


@pytest.mark.slow  # a moving-obstacle cell run, written and resumed: end to end
def test_dynamic_obstacle_cell_runs_and_resumes(tmp_path):
    """A cell with moving obstacles (its obstacles move in the env: test_env.py)."""
    cfg = stress.RunConfig(8, 1.0, None, 0.5)
    res, ran = stress.run_one("dcbf", cfg, str(tmp_path), maps=1, ev=EvalConfig(episode_s=1.0), log=lambda _: None)
    assert ran and res["signature"]["dynamic_fraction"] == 0.5 and res["config"]["key"].endswith("_dyn0.5")
    assert stress.run_one("dcbf", cfg, str(tmp_path), maps=1, ev=EvalConfig(episode_s=1.0))[1] is False


def test_moving_cells_from_before_the_cr_rule_are_left_out_of_tables(tmp_path):
    """A moving-obstacle run file without the first-violation CR rule in its signature counted re-hits of frozen
    drones: tables leave it out and name it; a static file needs no such key."""
    static, moving = stress.RunConfig(8, 0.5, None), stress.RunConfig(8, 0.5, None, 0.5)
    row = {"sr": 0.5, "cr": 0.1, "mfct": 3.0, "arrival": 0.5, "arrival_safe": 0.25, "speed": 1.0, "wall_s": 1.0}
    out, dwa = str(tmp_path), {"planner": stress.planner_digest("dwa")}
    _run_file(out, "dwa", static, row, dwa)
    _run_file(out, "dwa", moving, row, dwa)  # old rule: no "cr_events"
    _run_file(out, "apf", moving, row, {"planner": stress.planner_digest("apf"), "cr_events": stress.CR_EVENTS})
    res, stale = stress.load_results(out, ["dwa", "apf"], [static, moving])
    assert set(res["dwa"]) == {static.key} and set(res["apf"]) == {moving.key}
    assert stale == ["dwa__N8_rho0.5_vrand_dyn0.5 (CR counted re-hits of frozen drones)"]
