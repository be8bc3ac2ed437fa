"""Margin table (panodp_mjx/studies/margins.py) and its margin-input option (CPU, toy size); the env feeding that input
to the policies is tested in test_env.py."""

from __future__ import annotations

import os

import pytest

from panodp_mjx.config import ConfigError, EvalConfig
from panodp_mjx import cli
from panodp_mjx.studies import margins, stress
from panodp_mjx.studies.protocol import get_protocol


def _stress_config(*argv):
    return cli.stress_config(cli.build_parser().parse_args(["bench", "stress", *argv]))


def test_margins_option_and_input_clip(capsys):
    assert margins.DEFAULT_MARGINS == (0.0, 0.1, 0.2) and stress.StressConfig().margins is None
    assert _stress_config("--margins", "0, 0.1,0.2").margins == (0.0, 0.1, 0.2)
    assert _stress_config("--set", "margins=[0,0.1,0.2]").margins == (0.0, 0.1, 0.2)  # ints read as floats
    for bad, why in (((-0.1,), r"StressConfig.margins: \[-0.1\] must be margins >= 0 m"),
                     ((float("nan"),), "StressConfig.margins: must be finite"),
                     ((0.1, 0.1), r"StressConfig.margins: \[0.1\] given twice"),
                     ((), "StressConfig.margins: must be a non-empty list")):
        with pytest.raises(ConfigError, match=why):
            stress.StressConfig(margins=bad)
    with pytest.raises(ConfigError, match="StressConfig.panels: applies to the panel sweep, not the margin table"):
        stress.StressConfig(margins=(0.0,), panels=("a",))
    with pytest.raises(ConfigError, match="StressConfig.shard: applies to the panel sweep, not the margin table"):
        stress.StressConfig(margins=(0.0,), shard=(1, 2))
    # with margins, --configs may name any panel's keys (a-d); without, only the sweep's panels'
    assert stress.StressConfig(margins=(0.0,), configs=("N256_rho1_vrand_dyn0.25",)).configs
    with pytest.raises(ConfigError, match=r"StressConfig.configs: unknown configuration\(s\) \['N256_rho1_vrand_dyn"):
        stress.StressConfig(configs=("N256_rho1_vrand_dyn0.25",))
    with pytest.raises(SystemExit):  # not a number: the flag's own parser
        _stress_config("--margins", "0,x")
    assert "--margins: 'x' is not a number" in capsys.readouterr().err
    with pytest.raises(ValueError, match="margins.run"):  # the panel sweep refuses a margin-table config
        stress.run(stress.StressConfig(margins=(0.0,)))
    # a learned policy's margin input stays inside its training range; planners read none
    assert margins.training_margin_range("panodp") == (0.1, 0.3) == margins.training_margin_range("dpd")
    assert margins.training_margin_range("dcbf") is None
    assert margins.input_margin(0.0, (0.1, 0.3)) == 0.1 and margins.input_margin(0.5, (0.1, 0.3)) == 0.3
    assert margins.input_margin(0.2, (0.1, 0.3)) is None and margins.input_margin(0.0, None) is None
    paper = get_protocol("paper")
    proto, ev = margins.margin_eval_config("panodp", 0.0, paper)
    assert proto.name == "paper" and proto.margin_m == 0.0 and ev.margin_m == 0.0 and ev.input_margin_m == 0.1
    assert ev.max_episode_s == paper.max_episode_s and proto.clear_radius_m == paper.clear_radius_m
    assert margins.margin_eval_config("dwa", 0.0, paper)[1].input_margin_m is None
    assert margins.margin_eval_config("panodp", 0.2, paper)[1].input_margin_m is None
    with pytest.raises(ConfigError, match="input_margin_m"):
        EvalConfig(input_margin_m=-1.0)


@pytest.mark.slow  # four episodes, the tables and the CLI: end to end
def test_toy_margin_table(tmp_path):
    cfg = stress.RunConfig(8, 0.5)
    out = str(tmp_path)
    s = margins.run_margins(["goal", "dcbf", "no_such_method"], [cfg], (0.0, 0.2), out, maps=1, episode_s=0.5,
                            log=lambda _: None)
    assert sorted(s["ran"]) == ["m0.2/dcbf__N8_rho0.5_vrand", "m0.2/goal__N8_rho0.5_vrand",
                                "m0/dcbf__N8_rho0.5_vrand", "m0/goal__N8_rho0.5_vrand"]
    assert "no_such_method" in s["skipped"] and not s["failed"] and s["protocol"] == "paper"
    for mg in (0.0, 0.2):
        r = stress._read_json(os.path.join(margins.margin_dir(out, mg), "runs", "dcbf__N8_rho0.5_vrand.json"))
        assert r["signature"]["margin_m"] == mg and r["signature"]["planner"] == stress.planner_digest("dcbf")
        assert r["protocol"] == "paper" and set(r["mean"]) >= {"sr", "cr", "mfct", "arrival_safe"}
    md, tex = (open(p).read() for p in s["tables"])
    assert "protocol `paper`" in md and "margin 0 m SR (%) ↑" in md and "margin 0.2 m SR+arr (%) ↑" in md
    assert "| D-CBF |" in md and "Goal, no avoidance (ref.)" in md and "no_such_method" in md
    assert r"\begin{tabular}{l|cccc|cccc}" in tex and "protocol paper" in tex
    # a second call loads everything
    s2 = margins.run_margins(["goal", "dcbf"], [cfg], (0.0, 0.2), out, maps=1, episode_s=0.5, log=lambda _: None)
    assert s2["ran"] == [] and len(s2["already_done"]) == 4
    # the first invocation's record survives the second's summary
    saved = stress._read_json(os.path.join(out, "margins", "margin_summary.json"))
    assert saved["already_done"] == s2["already_done"] and len(saved["earlier"]) == 1
    assert sorted(saved["earlier"][0]["ran"]) == sorted(s["ran"]) and "earlier" not in saved["earlier"][0]
    # the front door: `panodp bench stress --margins` (StressConfig.margins -> margins.run); bad margins are
    # refused by field name before any work
    argv = ["bench", "stress", "--margins", "0,0.2", "--methods", "goal,dcbf", "--out", out, "--set", "maps=1",
            "--episode-s", "0.5", "--tables-only"]
    cfg = cli.stress_config(cli.build_parser().parse_args(argv))
    assert cfg.margins == (0.0, 0.2) and cfg.methods == ("goal", "dcbf") and cfg.n_maps == 1
    assert cli.main(argv) == 0 and os.path.exists(os.path.join(out, "margins", "margin_table.md"))
    assert cli.main(["bench", "stress", "--quick", "--set", "margins=[0,-1]", "--out", out]) == 2
