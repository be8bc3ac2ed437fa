"""The `panodp` front door: `panodp eval` built from its EvalRun (flags, --config, --set), the policy options shared
by `eval` and `render`, and `panodp train`'s options."""
import json

import pytest
import yaml

from panodp_mjx import cli
from panodp_mjx.errors import PanoDPError

CONFIG_CLASS = {"eval": "EvalRun", "render": "RenderConfig"}


def _config(cmd, *argv):
    args = cli.build_parser().parse_args([cmd, *argv])
    return cli.render_config(args) if cmd == "render" else cli.eval_config(args)


def _kwargs(cmd, *argv):
    return _config(cmd, *argv).controller_kwargs()


@pytest.mark.parametrize("cmd", ["eval", "render"])
def test_policy_options_reach_the_controller(cmd):
    assert _kwargs(cmd, "--controller", "panodp", "--checkpoint", "p", "--camera-width", "32", "--stitch", "min") \
        == {"checkpoint": "p", "camera_width": 32, "stitch": "min"}
    assert _kwargs(cmd, "--controller", "dpd", "--camera-width", "16") == {"camera_width": 16}
    assert _kwargs(cmd, "--controller", "orca") == {}


@pytest.mark.parametrize("cmd", ["eval", "render"])
@pytest.mark.parametrize("argv, flag, message", [
    (["--controller", "dpd", "--stitch", "min"], "stitch", "applies to panodp, no_gru, no_circular, not 'dpd'"),
    (["--controller", "orca", "--camera-width", "32"], "camera_width",
     "applies to panodp, dpd, no_gru, no_circular, concat_mlp, not 'orca'"),
    (["--controller", "goal", "--checkpoint", "x"], "checkpoint",
     "applies to panodp, dpd, no_gru, no_circular, concat_mlp, not 'goal'"),
    (["--controller", "goal", "--backend", "jax"], "backend",
     "applies to panodp, dpd, no_gru, no_circular, concat_mlp, not 'goal'"),
])
def test_policy_options_refused_for_other_controllers(cmd, argv, flag, message):
    named = f"{CONFIG_CLASS[cmd]}.{flag}:"
    with pytest.raises(PanoDPError, match=f"{named} {message}"):
        _kwargs(cmd, *argv)
    with pytest.raises(PanoDPError, match=f"{named} {message}"):  # the same rule for the field set through --set
        _kwargs(cmd, argv[0], argv[1], "--set", f"{flag}={argv[3]}")


def test_eval_policy_option_for_a_non_learned_controller_is_a_one_line_error(monkeypatch, capsys):
    from panodp_mjx.studies import episode
    monkeypatch.setattr(episode, "run", lambda cfg: pytest.fail("the run started"))
    assert cli.main(["eval", "--controller", "goal", "--stitch", "min", "--agents", "2"]) == 2
    err = capsys.readouterr().err
    assert err == "panodp eval: error: EvalRun.stitch: applies to panodp, no_gru, no_circular, not 'goal'\n"
    assert cli.main(["eval", "--set", "controller=dcbf", "--set", "camera_width=16"]) == 2
    assert ("EvalRun.camera_width: applies to panodp, dpd, no_gru, no_circular, concat_mlp, not 'dcbf'"
            in capsys.readouterr().err)


# A toy `panodp eval` (4 drones, 1 map, 1 s episodes, the goal controller): the same run through flags and through
# --config + --set. The scene has the structure of tests/test_episode_cache.py's (N = 4, rho_obs = 1), so the two
# share one compile through the session's compilation cache.
EVAL_VALUES = {"controller": "goal", "agents": 4, "density": 1.0, "speed": 1.5, "maps": 1, "episode_s": 1.0,
               "seed": 2, "quiet": True}


def _header_and_result(out: str, path) -> tuple[str, dict]:
    result = json.loads(path.read_text())
    for row in result["maps"]:
        row.pop("wall_s")
    return out.splitlines()[0], result


@pytest.mark.slow  # two whole evals (two compiles) through the CLI: end to end
def test_eval_through_config_and_set_equals_eval_through_flags(tmp_path, capsys):
    flags = ["--controller", "goal", "--agents", "4", "--density", "1", "--speed", "1.5", "--maps", "1",
             "--episode-s", "1", "--seed", "2", "--quiet"]
    assert cli.main(["eval", *flags, "--json", str(tmp_path / "flags.json")]) == 0
    by_flags = _header_and_result(capsys.readouterr().out, tmp_path / "flags.json")
    path = tmp_path / "eval.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in EVAL_VALUES.items() if k not in ("maps", "seed")}))
    assert cli.main(["eval", "--config", str(path), "--set", "maps=1", "--set", "seed=2",
                     "--set", f"json={tmp_path / 'config.json'}"]) == 0
    by_config = _header_and_result(capsys.readouterr().out, tmp_path / "config.json")
    assert by_config == by_flags
    header, result = by_flags
    assert header == ("protocol=paper controller=goal layout=circle-swap N=4 rho=1.0 speed=1.5 maps=1 seed=2 "
                      f"device={result['config']['device']}")
    expected = {k: EVAL_VALUES[k] for k in ("controller", "agents", "density", "speed", "maps", "seed")}
    assert {k: result["config"][k] for k in expected} == expected and result["config"]["protocol"] == "paper"
    assert result["maps"][0]["episode_s"] == pytest.approx(1.0)


def test_eval_config_defaults_and_flags_over_set_over_file(tmp_path):
    from panodp_mjx.studies.episode import EvalRun
    default = EvalRun(controller="goal")
    assert _config("eval", "--controller", "goal") == default
    assert (default.agents, default.maps, default.speed, default.episode_s) == (64, 3, None, None)
    assert default.protocol == "paper" and not default.quiet and default.json is None
    path = tmp_path / "eval.yaml"
    path.write_text("controller: dpd\nmaps: 5\nspeed: 2\nprotocol: v1\n")
    cfg = _config("eval", "--config", str(path), "--set", "maps=4", "--set", "agents=8", "--agents", "16",
                  "--speed", "rand")
    assert (cfg.controller, cfg.maps, cfg.agents, cfg.speed, cfg.protocol) == ("dpd", 4, 16, None, "v1")


@pytest.mark.parametrize("word", ["rand", "random"])
def test_random_speed_word_in_set_and_yaml_means_null(tmp_path, word):
    path = tmp_path / "eval.yaml"
    path.write_text(f"controller: goal\nspeed: {word}\n")
    assert _config("eval", "--config", str(path)).speed is None
    assert _config("eval", "--controller", "goal", "--set", f"speed={word}").speed is None
    assert _config("render", "--set", f"speed={word}").speed is None


@pytest.mark.parametrize("argv, message", [
    (["--controller", "goal", "--set", "mapz=2"], r"EvalRun: unknown key(s) ['mapz']; allowed: ['agents'"),
    (["--controller", "goal", "--set", "maps=0"], "EvalRun.maps: must be an integer in [1, 1000], got 0"),
    (["--controller", "goal", "--set", "maps=two"], "EvalRun.maps: expected int, got 'two'"),
    (["--controller", "goal", "--set", "speed=-1"], "EvalRun.speed: must be > 0 (m/s) or null, got -1.0"),
    (["--controller", "goal", "--set", "layout=train"], "EvalRun.layout: 'train' is not one of 'circle-swap', "
                                                        "'bamboo'"),
    (["--controller", "goal", "--set", "protocol=v2"], "EvalRun.protocol: unknown protocol 'v2'; allowed: v1, paper"),
    (["--controller", "panodp", "--set", "camera_width=0"], "EvalRun.camera_width: must be an integer >= 1 or null, "
                                                             "got 0"),
    (["--controller", "panodp", "--set", "backend=cuda"], "EvalRun.backend: 'cuda' is not one of 'auto', 'jax', "
                                                           "'kernel'"),
    (["--controller", "panodp", "--set", "stitch=max"], "EvalRun.stitch: 'max' is not one of 'bilinear', 'min'"),
    (["--controller", "goal", "--set", "episode_s=4000"], "EvalRun.episode_s: must be in (0, 3600] (s) or null, "
                                                           "got 4000.0"),
    (["--controller", "goal", "--set", "seed=3000000000"], "EvalRun.seed: must be an integer in [0, 2147483647]"),
    (["--controller", "goal", "--set", "speed=fast"], "EvalRun.speed: expected float, got 'fast'"),
    (["--set", "controller=bogus"], "EvalRun.controller: unknown controller 'bogus'; allowed: goal, panodp"),
    (["--agents", "2"], "EvalRun.controller: is required (--controller NAME, or controller: NAME in --config / "
                        "--set); allowed: goal, panodp"),
    (["--controller", "goal", "--set", "json=OUT/r.txt"], "--json OUT/r.txt: the file name must end in .json"),
    (["--controller", "goal", "--set", "obstacles=OUT/none.xml"], "OUT/none.xml: cannot read obstacle file"),
    (["--config", "OUT/bad.yaml"], "OUT/bad.yaml: unknown key(s) ['agent']"),
])
def test_bad_eval_config_is_refused_by_name_before_any_work(tmp_path, monkeypatch, capsys, argv, message):
    from panodp_mjx.studies import episode
    monkeypatch.setattr(episode, "run", lambda cfg: pytest.fail("the run started"))
    (tmp_path / "bad.yaml").write_text("controller: goal\nagent: 4\n")
    argv = [x.replace("OUT", str(tmp_path)) for x in argv]
    assert cli.main(["eval", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("panodp eval: error: ") and err.count("\n") == 1
    assert message.replace("OUT", str(tmp_path)) in err


def test_bad_stitch_mode_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["render", "--stitch", "max"])
    assert "invalid choice: 'max'" in capsys.readouterr().err


def test_train_seed_sets_new_runs_and_is_refused_on_resume_with_another(tmp_path):
    from panodp_mjx.errors import ConfigError
    from panodp_mjx.learn import trainer
    args = cli.build_parser().parse_args(["train", "--config", "panodp_cpu", "--seed", "3"])
    assert args.seed == 3 and trainer.load_config(args.config, {"seed": args.seed}).seed == 3
    trainer._write_yaml(trainer.load_config("panodp_cpu", {"seed": 3}), str(tmp_path / trainer.CONFIG_FILE))
    resume = cli.build_parser().parse_args(["train", "--config", "panodp_cpu", "--resume", str(tmp_path), "--seed", "4"])
    with pytest.raises(ConfigError, match="started with seed 3; a resumed run keeps its seed"):
        trainer.main(resume)


def test_train_resume_reads_the_run_config_without_config_and_a_new_run_needs_one(tmp_path):
    from panodp_mjx.errors import ConfigError
    from panodp_mjx.learn import trainer
    parse = cli.build_parser().parse_args
    with pytest.raises(ConfigError, match="--config NAME_OR_PATH is required for a new run"):
        trainer.main(parse(["train", "--out", str(tmp_path / "new")]))
    with pytest.raises(ConfigError, match="no config.yaml there; pass --config"):
        trainer.main(parse(["train", "--resume", str(tmp_path)]))
    # With the run's config.yaml present, --resume alone loads it (the seed check below reads its seed).
    trainer._write_yaml(trainer.load_config("panodp_cpu", {"seed": 3}), str(tmp_path / trainer.CONFIG_FILE))
    with pytest.raises(ConfigError, match="started with seed 3"):
        trainer.main(parse(["train", "--resume", str(tmp_path), "--seed", "4"]))


def test_start_up_prints_no_warp_probe_noise():
    """MJX prints 'Failed to import warp' when the optional warp package is absent; importing through the
    package (as every command does) silences it and keeps MJX usable."""
    import importlib.util
    import os
    import subprocess
    import sys
    if importlib.util.find_spec("warp") is not None:
        pytest.skip("warp is installed: MJX prints nothing to silence")
    code = "import panodp_mjx; from mujoco import mjx; import mujoco.mjx.warp as w; print('warp', w.WARP_INSTALLED)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "warp False" and "Failed to import" not in res.stderr + res.stdout


def test_train_set_overrides_nested_fields_and_refuses_unknown_keys_by_name():
    from panodp_mjx.config import parse_overrides
    from panodp_mjx.errors import ConfigError
    from panodp_mjx.learn import trainer
    args = cli.build_parser().parse_args(["train", "--config", "panodp_cpu", "--set", "grad_decay_per_second=false",
                                          "--set", "dyn.n_substeps=2", "--set", "lr=5e-4"])
    over = parse_overrides(args.set)
    assert over == {"grad_decay_per_second": False, "dyn": {"n_substeps": 2}, "lr": 5e-4}
    base, tc = trainer.load_config("panodp_cpu"), trainer.load_config("panodp_cpu", over)
    assert (tc.grad_decay_per_second, tc.dyn.n_substeps, tc.lr) == (False, 2, 5e-4)
    assert tc.dyn.ctrl_hz == base.dyn.ctrl_hz and tc.sensor == base.sensor  # the rest of the nested config stays
    assert tc.step_decay == pytest.approx(base.grad_decay) and base.step_decay > base.grad_decay
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['n_subteps'\]"):
        trainer.load_config("panodp_cpu", parse_overrides(["dyn.n_subteps=2"]))
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_overrides(["lr"])
    with pytest.raises(ConfigError, match="n_substeps"):
        trainer.load_config("panodp_cpu", parse_overrides(["dyn.n_substeps=0"]))


def test_train_set_is_refused_on_resume(tmp_path):
    from panodp_mjx.errors import ConfigError
    from panodp_mjx.learn import trainer
    trainer._write_yaml(trainer.load_config("panodp_cpu"), str(tmp_path / trainer.CONFIG_FILE))
    args = cli.build_parser().parse_args(["train", "--resume", str(tmp_path), "--set", "lr=1e-4"])
    with pytest.raises(ConfigError, match="--set applies to a new run"):
        trainer.main(args)


@pytest.mark.parametrize("controller", ["concat_mlp", pytest.param("no_gru", marks=pytest.mark.slow)])
def test_eval_runs_a_shipped_table1_ablation_as_a_controller(controller, tmp_path, capsys):
    """The Table I ablations are controllers with shipped policies (resources.SHIPPED_POLICIES): an evaluation
    episode through the CLI, with the policy's own input (views for concat_mlp, the panorama for no_gru)."""
    out = tmp_path / "e.json"
    argv = ["eval", "--controller", controller, "--agents", "2", "--density", "0.5", "--maps", "1",
            "--episode-s", "1", "--seed", "1", "--quiet", "--json", str(out)]
    if controller == "concat_mlp":  # its input is the views themselves: a narrower camera is refused, by name
        assert cli.main([*argv, "--camera-width", "8"]) == 2
        err = capsys.readouterr().err
        assert "--camera-width 8:" in err and "image_input 'views'" in err and "64 x 64" in err and not out.exists()
    assert cli.main([*argv, "--camera-width", "64" if controller == "concat_mlp" else "8"]) == 0
    result = json.loads(out.read_text())
    assert result["config"]["controller"] == controller and len(result["maps"]) == 1
    assert result["maps"][0]["episode_s"] == pytest.approx(1.0)
