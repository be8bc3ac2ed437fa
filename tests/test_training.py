"""Training: a tiny run lowers the loss, checkpoints resume exactly, configs are validated, data parallel = serial."""

import json
import os
import re
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from panodp_mjx import resources
from panodp_mjx.learn import training
from panodp_mjx.policy import checkpoint, network as policy
from panodp_mjx.errors import ConfigError, FileFormatError, RunDirError
from panodp_mjx.learn import trainer


EVAL_KEYS = [jax.random.PRNGKey(100 + i) for i in range(4)]


def _held_out_loss(tr, params):
    """Mean loss on four fixed random batches of worlds (the training batches are fresh every iteration), read from
    the compiled training step: its logged loss is the loss at the weights it is given, on the worlds its RNG draws."""
    ts0 = tr.init_state().replace(params=params)
    replicated = jax.sharding.NamedSharding(tr.mesh, jax.sharding.PartitionSpec())  # as init_state places it: the
    losses = []                                                                    # step's cache key holds the mesh
    for k in EVAL_KEYS:  # copies: the step donates its input
        ts = jax.device_put(jax.tree_util.tree_map(jax.numpy.array, ts0.replace(rng=k)), replicated)
        losses.append(float(tr.step(ts)[1]["loss"]))
    return float(np.mean(losses))


# A tiny run killed with SIGKILL at iteration KILL_AT (checkpoints every 10 iterations: the last one at 10). The
# child reads tiny_run's compiled step from a persistent compilation cache, so the suite pays the compile once.
KILL_AT = 13
_KILLED = textwrap.dedent("""
    import dataclasses, os, signal, sys
    from panodp_mjx.learn import training
    from panodp_mjx.learn import trainer
    tc = trainer.load_config("tiny")
    tr = training.make_trainer(tc)
    step = tr.step
    def killing_step(ts):
        if int(ts.step) == int(sys.argv[2]):
            os.kill(os.getpid(), signal.SIGKILL)
        return step(ts)
    trainer.run(tc, sys.argv[1], progress=False, trainer=dataclasses.replace(tr, step=killing_step))
""")


@pytest.fixture(scope="module")
def compile_cache(tmp_path_factory, request):
    """A persistent compilation cache folder, on while tiny_run compiles (only if the SIGKILL test runs)."""
    if not any(item.name.startswith("test_sigkill") for item in request.session.items):
        yield None
        return
    from jax.experimental.compilation_cache import compilation_cache as cc
    folder = str(tmp_path_factory.mktemp("jax_cache"))
    old = jax.config.jax_compilation_cache_dir, jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    cc.reset_cache()
    yield folder
    jax.config.update("jax_compilation_cache_dir", old[0])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", old[1])
    cc.reset_cache()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, compile_cache):
    run_dir = str(tmp_path_factory.mktemp("tiny"))
    tc = trainer.load_config("tiny")
    tr = training.make_trainer(tc)
    before = _held_out_loss(tr, tr.init_state().params)
    summary = trainer.run(tc, run_dir, iters=30, progress=False, trainer=tr)
    ts = checkpoint.restore_train_state(checkpoint.list_checkpoints(run_dir)[-1], tr.init_state())
    after = _held_out_loss(tr, ts.params)
    return tc, run_dir, summary, (before, after), tr


@pytest.fixture(scope="module")
def killed_child(tiny_run, compile_cache, tmp_path_factory):
    """(run folder, Popen, stderr file) of the tiny run killed at KILL_AT, started once tiny_run has compiled."""
    run_dir = str(tmp_path_factory.mktemp("killed") / "run")
    err = open(os.path.join(os.path.dirname(run_dir), "stderr.txt"), "w")
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAX_COMPILATION_CACHE_DIR": compile_cache}
    proc = subprocess.Popen([sys.executable, "-c", _KILLED, run_dir, str(KILL_AT)], stdout=subprocess.DEVNULL,
                            stderr=err, env=env)
    yield run_dir, proc, err.name
    if proc.poll() is None:
        proc.kill()
    err.close()


def test_tiny_run_lowers_loss(tiny_run):
    tc, run_dir, summary, (before, after), _ = tiny_run
    rows = trainer.read_log(run_dir)
    assert summary["iterations"] == 30 and len(rows) == 30
    loss = np.array([r["loss"] for r in rows])
    assert np.all(np.isfinite(loss)) and all(np.isfinite(r["grad_norm"]) for r in rows)
    assert summary["skipped"] == 0
    from panodp_mjx.provenance import versions
    assert summary["versions"] == versions() == checkpoint.read_meta(os.path.join(run_dir, "policy"))["versions"]
    assert after < 0.85 * before, (before, after)
    for key in trainer.TABLE_KEYS:
        assert key in rows[-1]
    assert os.path.isfile(os.path.join(run_dir, trainer.CURVE_FILE))


def test_resume_continues_the_same_run(tiny_run, tmp_path):
    tc, run_dir, _, _, tr = tiny_run
    # Run A: 4 iterations straight. Run B: 2 iterations, stop, resume to 4. Same parameters and RNG.
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    trainer.run(tc, a, iters=4, progress=False, trainer=tr)
    trainer.run(tc, b, iters=2, progress=False, trainer=tr)
    trainer.run(tc, b, iters=4, resume=True, progress=False, trainer=tr)
    target = tr.init_state()
    sa = checkpoint.restore_train_state(checkpoint.list_checkpoints(a)[-1], target)
    sb = checkpoint.restore_train_state(checkpoint.list_checkpoints(b)[-1], target)
    assert int(sa.step) == int(sb.step) == 4
    np.testing.assert_array_equal(np.asarray(sa.rng), np.asarray(sb.rng))
    for x, y in zip(jax.tree_util.tree_leaves(sa.params), jax.tree_util.tree_leaves(sb.params)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-6, atol=1e-7)
    la = [r["loss"] for r in trainer.read_log(a)]
    lb = [r["loss"] for r in trainer.read_log(b)]
    np.testing.assert_allclose(la, lb, rtol=1e-5)


def _corrupt(ckpt_dir: str) -> None:
    """Truncates every data file of an Orbax checkpoint to half its size."""
    for root, _, files in os.walk(ckpt_dir):
        for name in files:
            path = os.path.join(root, name)
            size = os.path.getsize(path)
            with open(path, "r+b") as f:
                f.truncate(size // 2)


def test_corrupt_newest_checkpoint_falls_back_to_the_previous_one(tiny_run, tmp_path, capfd):
    import dataclasses
    tc, ref_dir, _, _, tr = tiny_run
    tc2 = dataclasses.replace(tc, checkpoint_every=2)
    b = str(tmp_path / "b")
    trainer.run(tc2, b, iters=4, progress=False, trainer=tr)
    assert [checkpoint.checkpoint_step(p) for p in checkpoint.list_checkpoints(b)] == [2, 4]
    _corrupt(checkpoint.list_checkpoints(b)[-1])
    capfd.readouterr()
    trainer.run(tc2, b, iters=4, resume=True, progress=False, trainer=tr)
    out = capfd.readouterr()
    assert "ckpt_00000004: unreadable checkpoint" in out.err and "falling back" in out.err
    assert "ckpt_00000002 at iteration 2" in out.out
    rows = trainer.read_log(b)
    assert [r["iter"] for r in rows] == [1, 2, 3, 4]  # iterations 3 and 4 redone once, equal to the uninterrupted run
    np.testing.assert_array_equal([r["loss"] for r in rows], [r["loss"] for r in trainer.read_log(ref_dir)[:4]])
    assert int(checkpoint.restore_train_state(checkpoint.list_checkpoints(b)[-1], tr.init_state()).step) == 4
    for p in checkpoint.list_checkpoints(b):  # no readable checkpoint left: a clear error, no traceback
        _corrupt(p)
    with pytest.raises(FileFormatError, match="no readable checkpoint"):
        trainer.run(tc2, b, iters=4, resume=True, progress=False, trainer=tr)


def test_new_run_into_an_old_runs_folder_is_refused_and_overwrite_moves_it_aside(tiny_run, tmp_path):
    tc, _, _, _, tr = tiny_run
    d = str(tmp_path / "run")
    trainer.run(tc, d, iters=2, progress=False, trainer=tr)
    before = sorted(os.listdir(d))
    log = open(os.path.join(d, trainer.LOG_FILE)).read()
    with pytest.raises(RunDirError, match=r"already holds a run .*--resume .*--overwrite"):
        trainer.run(tc, d, iters=1, progress=False, trainer=tr)
    assert sorted(os.listdir(d)) == before and open(os.path.join(d, trainer.LOG_FILE)).read() == log
    trainer.run(tc, d, iters=1, progress=False, trainer=tr, overwrite=True)
    old = [n for n in os.listdir(tmp_path) if n.startswith("run.old-")]
    assert len(old) == 1 and sorted(os.listdir(tmp_path / old[0])) == before
    assert open(tmp_path / old[0] / trainer.LOG_FILE).read() == log
    assert [r["iter"] for r in trainer.read_log(d)] == [1]
    assert [checkpoint.checkpoint_step(p) for p in checkpoint.list_checkpoints(d)] == [1]


def test_exported_policy_round_trip(tiny_run):
    from panodp_mjx.policy import controller as policy_controller
    tc, run_dir, _, _, tr = tiny_run
    ctrl = policy_controller.load(os.path.join(run_dir, "policy"))
    ts = checkpoint.restore_train_state(checkpoint.list_checkpoints(run_dir)[-1], tr.init_state())
    img = np.random.default_rng(0).normal(size=(3,) + ctrl.pcfg.input_hw).astype(np.float32)
    st = np.random.default_rng(1).normal(size=(3, 10)).astype(np.float32)
    h = policy.initial_carry(ctrl.pcfg, 3)
    out1 = policy.apply(ctrl.params, ctrl.pcfg, h, img, st)
    out2 = policy.apply(ts.params, ctrl.pcfg, h, img, st)
    for x, y in zip(out1, out2):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_stitch_mode_override_of_an_exported_policy(tiny_run):
    from panodp_mjx.controllers import make
    policy_dir = os.path.join(tiny_run[1], "policy")
    base = make("panodp", checkpoint=policy_dir)
    ctrl = make("panodp", checkpoint=policy_dir, stitch="min")
    assert base.pano.stitch == "bilinear" and ctrl.pano.stitch == "min"
    assert ctrl.pano == base.pano.__class__(**{**base.pano.__dict__, "stitch": "min"}) and ctrl.sensor == base.sensor


def test_warm_start_from_exported_policy(tiny_run, tmp_path):
    tc, run_dir, _, _, tr = tiny_run
    src, _ = checkpoint.load_policy(os.path.join(run_dir, "policy"), tr.init_state().params)
    warm = str(tmp_path / "warm")
    trainer.run(tc, warm, iters=0, progress=False, trainer=tr, init_policy=os.path.join(run_dir, "policy"))
    got, meta = checkpoint.load_policy(os.path.join(warm, "policy"), tr.init_state().params)
    assert meta["init_iterations"] == 30 and meta["total_iterations"] == 30 and meta["iteration"] == 0
    for x, y in zip(jax.tree_util.tree_leaves(src), jax.tree_util.tree_leaves(got)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    fresh = tr.init_state().params
    assert any(not np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree_util.tree_leaves(src), jax.tree_util.tree_leaves(fresh)))
    with pytest.raises(ConfigError, match="does not match"):  # the shipped DPD policy is another variant
        trainer.run(tc, str(tmp_path / "bad"), iters=0, progress=False, trainer=tr,
                    init_policy=resources.shipped_policy_dir("dpd"))


def test_summary_row_is_the_tail_mean_of_the_log(tiny_run):
    from panodp_mjx.learn import summarize
    _, run_dir, _, _, _ = tiny_run
    rows = trainer.read_log(run_dir)
    m = summarize.tail_means(rows, last=5)
    np.testing.assert_allclose(m["loss"], np.mean([r["loss"] for r in rows[-5:]]), rtol=1e-12)
    table = summarize.markdown([run_dir], last=5).splitlines()
    assert len(table) == 3 and f"| {rows[-1]['iter']} |" in table[2]
    assert f"{m['succ']:.3f}" in table[2]
    with_paper = summarize.markdown([run_dir], last=5, paper=True).splitlines()
    assert len(with_paper) == 3 + len(summarize.PAPER_TABLE_I)
    assert with_paper[4] == ("| PanoDP, paper | 50000 | — | 0.289 | 0.966 | 1.558 | 0.003 | 0.091 | 0.071 | 15.08 | 3.42 "
                             "| 2.56 | 0.091 | 1.62 |")
    assert all(len(v) == len(summarize.COLUMNS) for v in summarize.PAPER_TABLE_I.values())


def test_summary_plot_and_bad_input(tiny_run, tmp_path, capsys):
    from panodp_mjx.learn import summarize
    _, run_dir, _, _, _ = tiny_run
    png = tmp_path / "sub" / "curves.png"
    assert summarize.main([run_dir, run_dir, "--plot", str(png), "--paper"]) == 0
    assert png.stat().st_size > 10_000 and "PanoDP, paper" in capsys.readouterr().out
    for argv, msg in (([str(tmp_path / "nope")], "no log.jsonl"), ([run_dir, "--last", "0"], "--last: must be >= 1")):
        with pytest.raises(SystemExit):
            summarize.main(argv)
        assert msg in capsys.readouterr().err


def test_config_validation_names_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nhorizn: 10\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*horizn"):
        trainer.load_config(str(bad))
    bad.write_text("batch_drones: 12\ndrones_per_world: 8\n")
    with pytest.raises(ConfigError, match="batch_drones"):
        trainer.load_config(str(bad))
    bad.write_text("variant: transformer\n")
    with pytest.raises(ConfigError, match="variant"):
        trainer.load_config(str(bad))
    bad.write_text("sensor:\n  fov_deg: 200\n")
    with pytest.raises(ConfigError, match="fov_deg"):
        trainer.load_config(str(bad))
    with pytest.raises(ConfigError, match="no such config"):
        trainer.load_config("does_not_exist")


def test_every_shipped_config_loads():
    for name in trainer.available_configs():
        tc = trainer.load_config(name)
        assert tc.name == name


_TWO_DEVICE = textwrap.dedent("""
    import os, json
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    import jax, numpy as np
    jax.config.update("jax_disable_most_optimizations", True)  # compile time dominates; both runs use the flag
    from panodp_mjx.learn import trainer
    from panodp_mjx.learn import training
    tc = trainer.load_config("tiny", {"batch_drones": 16, "horizon": 4})
    out = {}
    for k in (1, 2):
        tr = training.make_trainer(tc, devices=jax.devices()[:k])
        ts = tr.init_state()
        ts, log = tr.step(ts)
        out[k] = {"loss": float(log["loss"]),
                  "params": [np.asarray(x).ravel()[:50].tolist() for x in jax.tree_util.tree_leaves(ts.params)]}
    print(json.dumps({"n_devices": len(jax.devices()), "out": out}))
""")


@pytest.fixture(scope="module", autouse=True)
def two_device_child(request, tmp_path_factory):
    """The two-device comparison's interpreter (it needs its own: the host device count is fixed when JAX starts),
    started when this module's first test starts, so that it compiles on the second core while tiny_run compiles on
    the first; (Popen, stdout file, stderr file), or None when the two-device test is not selected."""
    if not any(item.name == "test_two_device_step_equals_one_device_step" for item in request.session.items):
        yield None
        return
    folder = tmp_path_factory.mktemp("two_device")
    out, err = open(folder / "stdout.txt", "w+"), open(folder / "stderr.txt", "w+")
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    proc = subprocess.Popen([sys.executable, "-c", _TWO_DEVICE], stdout=out, stderr=err, env=env)
    yield proc, out.name, err.name
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    out.close()
    err.close()


@pytest.mark.slow
def test_two_device_step_equals_one_device_step(two_device_child):
    proc, out, err = two_device_child
    assert proc.wait(timeout=900) == 0, open(err).read()[-3000:]
    data = json.loads(open(out).read().strip().splitlines()[-1])
    assert data["n_devices"] == 2
    one, two = data["out"]["1"], data["out"]["2"]
    np.testing.assert_allclose(one["loss"], two["loss"], rtol=1e-5)
    for a, b in zip(one["params"], two["params"]):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_non_finite_step_is_skipped_and_counted(tiny_run):
    tc, _, _, _, tr = tiny_run
    ts = tr.init_state()
    leaves, treedef = jax.tree_util.tree_flatten(ts.params)
    poisoned = [leaves[0].at[(0,) * leaves[0].ndim].set(np.nan)] + leaves[1:]
    ts = ts.replace(params=jax.tree_util.tree_unflatten(treedef, poisoned))
    before = [np.asarray(x) for x in jax.tree_util.tree_leaves(ts.params)]
    ts2, log = tr.step(ts)
    assert not bool(log["finite"]) and int(ts2.skipped) == 1 and int(ts2.step) == 1
    for x, y in zip(before, jax.tree_util.tree_leaves(ts2.params)):
        np.testing.assert_array_equal(x, np.asarray(y))  # update not applied (NaN stays where it was)


def test_shipped_policy_pairs_load_and_have_equal_budgets():
    """The default pair (the paper-size runs at their picked iterations) and the reduced pair (`cpu_1050/`, the
    default before) load as controllers; within the reduced pair the two variants had the same training budget and
    schedule, the default pair the same schedule and batch (iterations picked per policy); so do the reduced Table
    I's five exports; the ablation controllers load the paper-size ablations at the paper-size PanoDP's 5 000."""
    from panodp_mjx.controllers import make
    from panodp_mjx.policy.controller import ASSETS
    budget = lambda m: (m.get("total_iterations", m["iteration"]), m["train_config"]["iters"],
                        m["train_config"]["batch_drones"], m["train_config"]["horizon"])
    for pair in ({v: os.path.join("cpu_1050", v) for v in resources.LEARNED_CONTROLLERS}, resources.DEFAULT_POLICIES):
        metas = {}
        for v, rel in pair.items():
            d = os.path.join(ASSETS, *rel.split("/"))
            metas[v] = json.load(open(os.path.join(d, "meta.json")))
            assert metas[v]["variant"] == v
            assert make(v, checkpoint=d).name == v
        if pair is resources.DEFAULT_POLICIES:
            assert budget(metas["panodp"])[1:] == budget(metas["dpd"])[1:] == (5000, 1024, 165)
        else:
            assert budget(metas["panodp"]) == budget(metas["dpd"]) == (1050, 20000, 32, 64)
    assert make("panodp").name == "panodp" and resources.shipped_policy_dir("panodp").endswith(
        os.path.join("paper5k_it1179", "panodp"))
    # the reduced Table I's five exports (the ablation controllers' shipped policies among them): each loads as its
    # own variant, and all five had the same budget and schedule (1 050 iterations of a 1 050-iteration cosine)
    from panodp_mjx.policy.controller import load
    table = os.path.join(ASSETS, "table1_1050")
    assert sorted(os.listdir(table)) == sorted(resources.POLICY_CONTROLLERS)
    budgets = set()
    for v in sorted(os.listdir(table)):
        d = os.path.join(table, v)
        assert load(d, variant=v).pcfg.variant == v
        budgets.add(budget(json.load(open(os.path.join(d, "meta.json")))))
    assert budgets == {(1050, 1050, 32, 64)}, budgets
    # the ablation controllers' shipped policies: the paper-size runs at the end of their schedules, the budget of
    # the paper-size PanoDP export at 5 000 (B = 1024, T = 165)
    pano5k = json.load(open(os.path.join(ASSETS, "paper5k_it5000", "panodp", "meta.json")))
    for v in resources.ABLATION_CONTROLLERS:
        d = resources.shipped_policy_dir(v)
        assert d == os.path.join(ASSETS, f"paper5k_{v}_it5000", v)
        meta = json.load(open(os.path.join(d, "meta.json")))
        assert meta["variant"] == v and make(v).name == v
        assert budget(meta) == budget(pano5k) == (5000, 5000, 1024, 165), v


def _paper_size_exports(prefix: str) -> list[tuple[int, str]]:
    """(iterations, folder) of the shipped exports named `<prefix><iterations>`, in iteration order."""
    import re
    from panodp_mjx.policy.controller import ASSETS
    return sorted((int(m.group(1)), d) for d in os.listdir(ASSETS) if (m := re.fullmatch(prefix + r"(\d+)", d)))


def test_paper_size_exports_are_one_run_at_the_papers_configuration():
    """The paper-size PanoDP exports (`assets/policies/paper5k_it<N>/panodp`) load as PanoDP, record N iterations of
    the fixed 5 000-iteration schedule at B = 1024, T = 165 with four 64 x 64 cameras, and each later export
    continues the one before it (so together they are one run, as docs/TRAINING.md reports)."""
    from panodp_mjx.policy.controller import ASSETS, load
    found = _paper_size_exports("paper5k_it")
    assert found, "no assets/policies/paper5k_it<N>/panodp export"
    before = None
    for n, d in found:
        pdir = os.path.join(ASSETS, d, "panodp")
        meta = json.load(open(os.path.join(pdir, "meta.json")))
        tc = meta["train_config"]
        assert load(pdir, variant="panodp").pcfg.variant == "panodp"
        assert trainer._policy_iterations(pdir) == n, d
        assert (tc["iters"], tc["batch_drones"], tc["horizon"]) == (5000, 1024, 165), d
        assert (tc["sensor"]["width"], tc["sensor"]["height"], len(tc["sensor"]["cam_yaws_deg"])) == (64, 64, 4), d
        if before is not None:  # it continues an export of the same run at or after the one before it in the tree
            m = re.fullmatch(r"assets/policies/paper5k_it(\d+)/panodp", meta["init_policy"])
            assert m and before <= int(m.group(1)) < n, d
        before = n


def test_paper_size_dpd_export_differs_from_panodp_only_in_its_variant_and_camera():
    """The paper-size DPD-dagger export (`assets/policies/paper5k_dpd_it<N>/dpd`) loads as DPD, records N iterations
    of the same fixed 5 000-iteration schedule, and its training config is the paper-size PanoDP export's but for
    the run name, the variant and the one forward 79 deg 64 x 48 camera (the paper's only differences)."""
    from panodp_mjx.policy.controller import ASSETS, load
    found = _paper_size_exports("paper5k_dpd_it")
    assert len(found) == 1, found
    n, d = found[0]
    ddir = os.path.join(ASSETS, d, "dpd")
    assert load(ddir, variant="dpd").pcfg.variant == "dpd" and trainer._policy_iterations(ddir) == n
    pano = _paper_size_exports("paper5k_it")[-1][1]
    tp, td = (json.load(open(os.path.join(ASSETS, *p, "meta.json")))["train_config"]
              for p in ((pano, "panodp"), (d, "dpd")))
    sp, sd = tp.pop("sensor"), td.pop("sensor")
    assert {k for k in tp.keys() | td.keys() if tp.get(k) != td.get(k)} == {"name", "variant"}
    assert {k for k in sp.keys() | sd.keys() if sp.get(k) != sd.get(k)} == {"cam_yaws_deg", "fov_deg", "height"}
    assert (td["iters"], td["batch_drones"], td["horizon"]) == (5000, 1024, 165)
    assert (sd["cam_yaws_deg"], sd["fov_deg"], sd["width"], sd["height"]) == ([0.0], 79.0, 64, 48)


def test_paper_size_ablation_exports_differ_from_panodp_only_in_their_variant():
    """The paper-size ablation exports (`assets/policies/paper5k_<variant>_it<N>/<variant>`, one per ablation trained
    so far, at least w/o GRU) load as their variant, record N iterations of the same fixed 5 000-iteration schedule,
    and their training config is the paper-size PanoDP export's but for the run name and the variant."""
    from panodp_mjx.policy.controller import ASSETS, load
    pano = _paper_size_exports("paper5k_it")[-1][1]
    tp = json.load(open(os.path.join(ASSETS, pano, "panodp", "meta.json")))["train_config"]
    trained = []
    for v in ("no_gru", "no_circular", "concat_mlp"):
        found = _paper_size_exports(f"paper5k_{v}_it")
        assert len(found) <= 1, found
        for n, d in found:
            vdir = os.path.join(ASSETS, d, v)
            assert load(vdir, variant=v).pcfg.variant == v and trainer._policy_iterations(vdir) == n
            tv = json.load(open(os.path.join(vdir, "meta.json")))["train_config"]
            assert {k for k in tp.keys() | tv.keys() if tp.get(k) != tv.get(k)} == {"name", "variant"}, d
            assert (tv["iters"], tv["batch_drones"], tv["horizon"]) == (5000, 1024, 165), d
            trained.append(v)
    assert "no_gru" in trained, trained


def test_tensorboard_events_beside_the_log(tiny_run, tmp_path):
    """The tiny run's folder holds TensorBoard events with every logged scalar, the learning rate and a panorama."""
    from panodp_mjx.learn import tb_log
    tc, run_dir, _, _, tr = tiny_run
    rows = trainer.read_log(run_dir)
    scalars, images = tb_log.read_events(run_dir)
    steps = [r["iter"] for r in rows]
    for key, name in (("loss", "loss/total"), ("l_col", "loss/col"), ("l_v", "loss/v"), ("succ", "table/succ"),
                      ("jerk", "table/jerk"), ("grad_norm", "train/grad_norm"), ("iter_s", "time/iter_s")):
        got = scalars[name]
        assert [s for s, _ in got] == steps, name
        np.testing.assert_allclose([v for _, v in got], [r[key] for r in rows], rtol=1e-6, err_msg=name)
    lr = dict(scalars["train/learning_rate"])
    assert lr[1] == pytest.approx(tc.lr) and lr[30] == pytest.approx(float(training.lr_schedule(tc)(29)))
    assert tc.lr_final < lr[30] < lr[15] < lr[1]
    assert images["panorama/depth"] == [1] and images["panorama/policy_input"] == [1]
    # Off: no event files.
    off = str(tmp_path / "off")
    trainer.run(tc, off, iters=1, progress=False, trainer=tr, tensorboard=False)
    assert trainer.read_log(off) and not [f for f in os.listdir(off) if f.startswith("events.out.tfevents")]


def test_no_tensorboard_flag_reaches_the_run(tmp_path, monkeypatch):
    from panodp_mjx import cli
    seen = {}
    monkeypatch.setattr(trainer, "run", lambda tc, run_dir, **kw: seen.update(kw))
    for argv, expected in ((["--no-tensorboard"], False), ([], True)):
        args = cli.build_parser().parse_args(["train", "--config", "tiny", "--out", str(tmp_path), *argv])
        assert trainer.main(args) == 0 and seen["tensorboard"] is expected


def test_missing_tensorboardx_is_refused_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboardX", None)
    run_dir = tmp_path / "run"
    with pytest.raises(ConfigError, match="needs tensorboardX.*--no-tensorboard"):
        trainer.run(trainer.load_config("tiny"), str(run_dir), iters=1, progress=False)
    assert not run_dir.exists()


@pytest.mark.slow
def test_sigkill_between_checkpoints_then_resume_loses_nothing(tiny_run, killed_child):
    """kill -9 after iteration 13 (newest checkpoint: 10), --resume to 30: every iteration logged once, and the
    weights and log equal the uninterrupted tiny_run's."""
    tc, ref_dir, _, _, tr = tiny_run
    run_dir, proc, err = killed_child
    assert proc.wait(timeout=600) == -9, open(err).read()[-3000:]
    assert [checkpoint.checkpoint_step(p) for p in checkpoint.list_checkpoints(run_dir)] == [10]
    assert [r["iter"] for r in trainer.read_log(run_dir)] == list(range(1, KILL_AT + 1))
    trainer.run(trainer.load_config(os.path.join(run_dir, trainer.CONFIG_FILE)), run_dir, resume=True,
                progress=False, trainer=tr)
    rows, ref = trainer.read_log(run_dir), trainer.read_log(ref_dir)
    assert [r["iter"] for r in rows] == list(range(1, 31))
    assert all(rows[i]["wall_s"] <= rows[i + 1]["wall_s"] for i in range(29))  # wall time continues
    np.testing.assert_array_equal([r["loss"] for r in rows], [r["loss"] for r in ref])
    target = tr.init_state()
    got = checkpoint.restore_train_state(checkpoint.list_checkpoints(run_dir)[-1], target)
    want = checkpoint.restore_train_state(checkpoint.list_checkpoints(ref_dir)[-1], target)
    assert int(got.step) == int(want.step) == 30
    for x, y in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.slow
def test_remat_modes_give_the_same_loss_and_gradient(tiny_run):
    """remat only changes what the backward pass stores or recomputes: one training step of "policy" equals
    tiny_run's "step" (the default) in loss, gradient norm and updated weights, to float32."""
    tc, _, _, _, tr = tiny_run
    assert tc.remat == "step"
    tr_p = training.make_trainer(trainer.load_config("tiny", {"remat": "policy"}))
    (s0, l0), (s1, l1) = tr.step(tr.init_state()), tr_p.step(tr_p.init_state())
    np.testing.assert_allclose(float(l0["loss"]), float(l1["loss"]), rtol=1e-6)
    assert float(l0["grad_norm"]) > 0
    np.testing.assert_allclose(float(l0["grad_norm"]), float(l1["grad_norm"]), rtol=1e-4)
    for a, b in zip(jax.tree_util.tree_leaves(s0.params), jax.tree_util.tree_leaves(s1.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-6)
    with pytest.raises(ConfigError, match=r"remat.*'everything'"):
        trainer.load_config("tiny", {"remat": "everything"})


def test_conv_dtype_reaches_the_policy():
    """conv_dtype: the config's choice is the trainer's policy arithmetic; an unknown type names the field."""
    tc = trainer.load_config("tiny", {"conv_dtype": "bfloat16"})
    assert training.make_trainer(tc).pcfg.conv_dtype == "bfloat16"
    with pytest.raises(ConfigError, match=r"conv_dtype.*'float16'"):
        trainer.load_config("tiny", {"conv_dtype": "float16"})


def test_continue_schedule_from_an_export(tiny_run, tmp_path):
    """--init POLICY --continue-schedule: iterations and learning rate go on from the policy's total; bad uses
    are refused before any work. The tiny run's export, relabelled as 28 iterations, continues to 30 on tiny_run's
    compiled trainer (same config, no second compile)."""
    import shutil
    import optax
    tc, run_dir, _, _, tr = tiny_run
    src = str(tmp_path / "policy28")
    shutil.copytree(os.path.join(run_dir, "policy"), src)
    meta_file = os.path.join(src, checkpoint.META_FILE)
    meta = json.load(open(meta_file))
    meta["total_iterations"] = 28
    json.dump(meta, open(meta_file, "w"))
    out = str(tmp_path / "cont")
    trainer.run(tc, out, progress=False, trainer=tr, init_policy=src, continue_schedule=True, tensorboard=False)
    rows = trainer.read_log(out)
    assert [r["iter"] for r in rows] == [29, 30]
    ts = checkpoint.restore_train_state(checkpoint.list_checkpoints(out)[-1], tr.init_state())
    assert int(ts.step) == 30
    kinds = (optax.ScaleByAdamState, optax.ScaleByScheduleState)
    counts = {type(s).__name__: int(s.count) for s in jax.tree_util.tree_leaves(
        ts.opt_state, is_leaf=lambda s: isinstance(s, kinds)) if isinstance(s, kinds)}
    # Adam counted its own 2 updates; the schedule stands at iteration 30
    assert counts == {"ScaleByAdamState": 2, "ScaleByScheduleState": 30}
    _, meta = checkpoint.load_policy(os.path.join(out, "policy"), tr.init_state().params)
    assert meta["total_iterations"] == 30 and meta["continued_from_iteration"] == 28
    with pytest.raises(ConfigError, match="schedule length iters=30"):  # the policy is at the schedule's end
        trainer.run(tc, str(tmp_path / "end"), progress=False, trainer=tr, init_policy=os.path.join(run_dir, "policy"),
                    continue_schedule=True, tensorboard=False)
    with pytest.raises(ConfigError, match="goes with --init"):
        trainer.run(tc, str(tmp_path / "none"), progress=False, trainer=tr, continue_schedule=True)
    assert not os.path.exists(str(tmp_path / "end")) and not os.path.exists(str(tmp_path / "none"))
