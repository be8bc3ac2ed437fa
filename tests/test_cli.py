"""The policy options shared by `panodp eval` and `panodp render` (cli.controller_kwargs)."""
import pytest

from panodp_mjx import cli
from panodp_mjx.errors import PanoDPError


def _kwargs(cmd, *argv):
    args = cli.build_parser().parse_args([cmd, *argv])
    return cli.render_config(args).controller_kwargs() if cmd == "render" else cli.controller_kwargs(args)


@pytest.mark.parametrize("cmd", ["eval", "render"])
def test_policy_options_reach_the_controller(cmd):
    assert _kwargs(cmd, "--controller", "panodp", "--checkpoint", "p", "--camera-width", "32", "--stitch", "min") \
        == {"checkpoint": "p", "camera_width": 32, "stitch": "min"}
    assert _kwargs(cmd, "--controller", "dpd", "--camera-width", "16") == {"camera_width": 16}
    assert _kwargs(cmd, "--controller", "orca") == {}


@pytest.mark.parametrize("cmd", ["eval", "render"])
@pytest.mark.parametrize("argv, flag, message", [
    (["--controller", "dpd", "--stitch", "min"], "stitch", "applies to panodp, not 'dpd'"),
    (["--controller", "orca", "--camera-width", "32"], "camera_width", "applies to panodp, dpd, not 'orca'"),
    (["--controller", "goal", "--checkpoint", "x"], "checkpoint", "applies to panodp, dpd, not 'goal'"),
])
def test_policy_options_refused_for_other_controllers(cmd, argv, flag, message):
    named = f"RenderConfig.{flag}:" if cmd == "render" else "--" + flag.replace("_", "-")
    with pytest.raises(PanoDPError, match=f"{named} {message}"):
        _kwargs(cmd, *argv)
    if cmd == "render":  # the same rule for the field set through --set
        with pytest.raises(PanoDPError, match=f"{named} {message}"):
            _kwargs(cmd, argv[0], argv[1], "--set", f"{flag}={argv[3]}")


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
