"""Run-folder rules of `panodp train` (docs/TRAINING.md): nothing refused here is compiled or written first."""

import os

import numpy as np
import pytest

from panodp_mjx import cli
from panodp_mjx.policy import checkpoint
from panodp_mjx.errors import ConfigError, RunDirError
from panodp_mjx.learn import trainer


def _main(*argv):
    return trainer.main(cli.build_parser().parse_args(["train", *argv]))


def test_new_run_into_a_non_empty_folder_is_refused_by_name(tmp_path):
    (tmp_path / "log.jsonl").write_text('{"iter": 1}\n')
    with pytest.raises(RunDirError, match=f"{tmp_path}: already holds a run \\(log.jsonl\\); pass --resume"):
        _main("--config", "tiny", "--out", str(tmp_path))
    assert (tmp_path / "log.jsonl").read_text() == '{"iter": 1}\n'


def test_resume_without_a_checkpoint_is_an_error(tmp_path):
    trainer._write_yaml(trainer.load_config("tiny"), str(tmp_path / trainer.CONFIG_FILE))
    (tmp_path / "log.jsonl").write_text('{"iter": 1}\n')
    with pytest.raises(RunDirError, match="no checkpoint .* there to resume from"):
        _main("--resume", str(tmp_path))


@pytest.mark.parametrize("argv, message", [
    (["--overwrite"], "--overwrite applies to a new run"),
    (["--init", "assets/policies/cpu_1050/panodp"], "--init applies to a new run"),
    (["--out", "elsewhere"], "a resumed run stays in its folder"),
])
def test_resume_refuses_new_run_options(tmp_path, argv, message):
    trainer._write_yaml(trainer.load_config("tiny"), str(tmp_path / trainer.CONFIG_FILE))
    with pytest.raises(ConfigError, match=message):
        _main("--resume", str(tmp_path), *argv)


def test_overwrite_moves_the_old_run_aside_and_never_deletes(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "log.jsonl").write_text("old\n")
    for _ in range(2):  # a second overwrite in the same second gets its own name
        moved = trainer.prepare_run_dir(str(d), resume=False, overwrite=True)
        assert moved and os.path.basename(moved).startswith("run.old-") and not d.exists()
        assert open(os.path.join(moved, "log.jsonl")).read() == "old\n"
        d.mkdir()
        (d / "log.jsonl").write_text("old\n")
    assert len([n for n in os.listdir(tmp_path) if n.startswith("run.old-")]) == 2
    assert trainer.prepare_run_dir(str(tmp_path / "new"), resume=False, overwrite=False) is None


def test_checkpoint_clean_up_orders_by_step_and_keeps_the_newest(tmp_path):
    state = {"w": np.arange(3, dtype=np.float32)}
    for step in (29, 30):  # an old run's checkpoints: later by name than step 2's
        checkpoint.save_train_state(str(tmp_path), step, state)
    checkpoint.save_train_state(str(tmp_path), 2, state)
    assert [checkpoint.checkpoint_step(p) for p in checkpoint.list_checkpoints(str(tmp_path))] == [2, 29, 30]
    for step in (99_999_999, 100_000_000, 100_000_001):  # nine digits sort before eight by name
        checkpoint.save_train_state(str(tmp_path), step, state)
    assert [checkpoint.checkpoint_step(p) for p in checkpoint.list_checkpoints(str(tmp_path))] \
        == [100_000_000, 100_000_001]


def test_log_is_cut_back_to_the_restored_step_and_a_torn_last_line_dropped(tmp_path, capsys):
    (tmp_path / "log.jsonl").write_text("".join(f'{{"iter": {i}, "loss": 1.0}}\n' for i in range(1, 8))
                                        + '{"iter": 8, "lo')
    kept = trainer.truncate_log(str(tmp_path), 5)
    assert [r["iter"] for r in kept] == [1, 2, 3, 4, 5] == [r["iter"] for r in trainer.read_log(str(tmp_path))]
    assert "dropped a torn last line" in capsys.readouterr().err
    (tmp_path / "log.jsonl").write_text('{"iter": 1}\nnot json\n{"iter": 3}\n')
    with pytest.raises(Exception, match=r"log.jsonl:2: not a JSON log row"):
        trainer.read_log(str(tmp_path))


@pytest.mark.parametrize("kwargs, message", [
    (dict(iters=-3), "--iters must be >= 0, got -3"),
    (dict(minutes=-1.0), "--minutes must be a finite number > 0, got -1"),
    (dict(minutes=float("nan")), "--minutes must be a finite number > 0, got nan"),
])
def test_negative_or_non_finite_budgets_are_refused_before_anything_is_written(tmp_path, kwargs, message):
    # The CLI parser refuses these too (tests/test_inputs.py); trainer.run checks again for library callers.
    with pytest.raises(ConfigError, match=message):
        trainer.run(trainer.load_config("tiny"), str(tmp_path / "r"), progress=False, **kwargs)
    assert not (tmp_path / "r").exists()
