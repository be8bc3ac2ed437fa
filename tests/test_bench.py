"""Benchmark scripts run end to end at toy sizes (CPU, ~15 s); their numbers are only meaningful on a GPU."""

from __future__ import annotations

import json
import os
import sys

import pytest

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench")


@pytest.mark.slow  # the bench script run whole: end to end
def test_sensing_parts_writes_every_part(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(BENCH)
    import bench_sensing_parts
    out = tmp_path / "parts.json"
    assert bench_sensing_parts.main(["--worlds", "2", "--drones", "2", "--obstacles", "5", "--res", "8",
                                     "--k", "1,4", "--repeats", "1", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    parts = [r["part"] for r in res["rows"]]
    assert parts == ["dirs", "cones", "select K=4", "full K=1", "full K=4"]
    assert all(r["ms"] > 0 and r["rays_per_s"] > 0 for r in res["rows"])
    assert res["rays"] == 2 * 2 * 4 * 8 * 8 and res["device"].startswith("cpu")
    # an all-sphere layout and a profiler trace whose kernel summary is readable
    trace = tmp_path / "trace"
    assert bench_sensing_parts.main(["--worlds", "1", "--drones", "2", "--obstacles", "3", "--res", "8", "--k", "2",
                                     "--repeats", "1", "--types", "sphere", "--trace", str(trace)]) == 0
    rows = bench_sensing_parts.summarize_trace(str(trace))
    assert rows and all(ms >= 0 and calls >= 1 and not name.startswith("$") for name, ms, calls in rows)
    sys.modules.pop("bench_sensing_parts", None)


def test_compare_runs_tables_equal_iteration_windows_and_plots(tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(BENCH)
    import compare_runs
    for name, scale in (("a", 1.0), ("b", 2.0)):
        d = tmp_path / name
        d.mkdir()
        rows = [{"iter": it, "loss": scale * it, "succ": 0.5} for it in range(5, 65, 5)]
        (d / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "c.png"
    assert compare_runs.main([str(tmp_path / "a"), str(tmp_path / "b"), "--windows", "10-20,50-60",
                              "--keys", "loss,succ", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| a | 15.000 | 0.500 |" in text and "| b | 30.000 | 0.500 |" in text  # mean of iterations 10, 15, 20
    assert "| a | 55.000 |" in text and out.stat().st_size > 1000
    import pytest
    with pytest.raises(SystemExit, match="expected LO-HI"):
        compare_runs.parse_windows("10:20")
    # a run in two segments ("a+c") is one run; its windows span the join; overlapping segments are refused
    c = tmp_path / "c"
    c.mkdir()
    (c / "log.jsonl").write_text("".join(json.dumps({"iter": it, "loss": 1000.0}) + "\n" for it in (65, 70)))
    assert compare_runs.main([f"{tmp_path / 'a'}+{c}", "--windows", "60-70", "--keys", "loss",
                              "--labels", "joined", "--out", str(out)]) == 0
    assert "| joined | 686.667 |" in capsys.readouterr().out  # (60 + 1000 + 1000) / 3
    # a run with no logged row in a window gets "–" there, not nan
    assert compare_runs.main([str(tmp_path / "a"), str(c), "--windows", "10-20", "--keys", "loss",
                              "--out", str(out)]) == 0
    assert "| c | – |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="does not follow"):
        compare_runs.read_rows(f"{c}+{tmp_path / 'a'}")
    sys.modules.pop("compare_runs", None)


def _train_archive(tmp_path, name: str, iters: list[int], resumed_at: int | None, cfg: str = "iters: 50\n") -> str:
    """A `bash bench/gpu.sh train` run archive: <name>/ with a checkpoint, the log, config, console and export."""
    import tarfile
    src = tmp_path / f"src_{name}_{iters[-1]}" / name
    (src / f"ckpt_{iters[-1]:08d}").mkdir(parents=True)
    (src / f"ckpt_{iters[-1]:08d}" / "state").write_text("x")
    (src / "policy").mkdir()
    (src / "policy" / "meta.json").write_text(json.dumps({"total_iterations": iters[-1]}))
    (src / "log.jsonl").write_text("".join(json.dumps({"iter": it, "loss": 1.0 / it}) + "\n" for it in iters))
    (src / "config.yaml").write_text(cfg)
    (src / "summary.json").write_text(json.dumps({"iterations": iters[-1]}))
    head = f"[train] resumed /x/runs/paper/{name}/ckpt_{resumed_at:08d} at iteration {resumed_at} (log cut back)\n" \
        if resumed_at is not None else "[train] new run\n"
    (src / "train.log").write_text(head + f"[train] stopped at iteration {iters[-1]}\n")
    archive = tmp_path / f"{name}_{iters[-1]}.tgz"
    with tarfile.open(archive, "w:gz") as t:
        t.add(src, arcname=name)
    return str(archive)


def test_gpu_keep_files_each_chunk_once_and_refuses_what_is_not_the_run(tmp_path, monkeypatch, capsys):
    """bench/gpu_keep.py: a resumed run's archive holds its whole log; the result folder gets only the rows each
    call added, one console per call, the config once; a wrong archive or another run's folder writes nothing."""
    monkeypatch.syspath_prepend(BENCH)
    import gpu_keep
    runs, res, exp = tmp_path / "runs", tmp_path / "res" / "r_11-30", tmp_path / "policy"
    # call 1 resumed the run at 10 and went to 20; the archive's log holds 5..20
    a1 = _train_archive(tmp_path, "r", [5, 10, 15, 20], resumed_at=10)
    assert gpu_keep.main([a1, str(res), "--runs-dir", str(runs), "--export", str(exp)]) == 0
    assert "2 log rows (iterations 15-20)" in capsys.readouterr().out
    assert [json.loads(x)["iter"] for x in (res / "log.jsonl").read_text().splitlines()] == [15, 20]
    assert (runs / "r" / "ckpt_00000020").is_dir() and json.loads((exp / "meta.json").read_text())["total_iterations"] == 20
    # call 2 resumed at 20 and went to 30: rows 25 and 30 are added, console 2, the previous run folder kept as .prev
    a2 = _train_archive(tmp_path, "r", [5, 10, 15, 20, 25, 30], resumed_at=20)
    assert gpu_keep.main([a2, str(res), "--runs-dir", str(runs)]) == 0
    assert [json.loads(x)["iter"] for x in (res / "log.jsonl").read_text().splitlines()] == [15, 20, 25, 30]
    assert sorted(os.listdir(res)) == ["config.yaml", "log.jsonl", "summary.json", "train_chunk1.log", "train_chunk2.log"]
    assert (runs / "r" / "ckpt_00000030").is_dir() and (runs / "r.prev" / "ckpt_00000020").is_dir()
    capsys.readouterr()
    before = {f: (res / f).read_text() for f in os.listdir(res)}
    # the same archive again, another run's config, an archive without a checkpoint, a missing file: refused by name
    assert gpu_keep.main([a2, str(res), "--runs-dir", str(runs)]) == 2
    assert "no log rows after iteration 30" in capsys.readouterr().err
    a3 = _train_archive(tmp_path, "r", [35, 40], resumed_at=30, cfg="iters: 99\n")
    assert gpu_keep.main([a3, str(res), "--runs-dir", str(runs)]) == 2
    assert "config.yaml: differs" in capsys.readouterr().err
    import shutil, tarfile
    bare = tmp_path / "bare"
    shutil.copytree(tmp_path / "src_r_30" / "r", bare / "r")
    shutil.rmtree(bare / "r" / "ckpt_00000030")
    with tarfile.open(tmp_path / "bare.tgz", "w:gz") as t:
        t.add(bare / "r", arcname="r")
    assert gpu_keep.main([str(tmp_path / "bare.tgz"), str(res), "--runs-dir", str(runs)]) == 2
    assert "holds no checkpoint" in capsys.readouterr().err
    assert gpu_keep.main([str(tmp_path / "nothing.tgz"), str(res)]) == 2
    assert "nothing.tgz: no such file" in capsys.readouterr().err
    assert {f: (res / f).read_text() for f in os.listdir(res)} == before and (runs / "r" / "ckpt_00000030").is_dir()
    # a fresh run (no resume line) into a new folder keeps all its rows
    a4 = _train_archive(tmp_path, "f", [1, 5, 10], resumed_at=None)
    assert gpu_keep.main([a4, str(tmp_path / "res" / "f"), "--runs-dir", str(runs)]) == 0
    assert [json.loads(x)["iter"] for x in (tmp_path / "res" / "f" / "log.jsonl").read_text().splitlines()] == [1, 5, 10]
    sys.modules.pop("gpu_keep", None)


@pytest.mark.slow  # the bench script run whole: end to end
def test_stitch_bench_times_both_orders_and_finds_them_equal(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(BENCH)
    import bench_stitch
    out = tmp_path / "stitch.json"
    assert bench_stitch.main(["--worlds", "2", "--drones", "2", "--res", "16", "--repeats", "1",
                              "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert [r["way"] for r in res["rows"]] == ["preprocess(stitch)", "panorama_input", "panorama_input, no noise",
                                               "panorama_input, unsafe_rbg noise", "noise draw alone"]
    assert all(r["ms"] > 0 for r in res["rows"]) and res["max_abs_diff"] <= 1e-6
    sys.modules.pop("bench_stitch", None)


def test_profile_scopes_names_a_fusion_by_the_scopes_it_calls(tmp_path, monkeypatch):
    """A fusion line without op_name (XLA keeps only its scheduling name) is attributed to the most common scope of
    the computation it calls; instructions with an op_name keep their own."""
    monkeypatch.syspath_prepend(BENCH)
    import profile_scopes
    hlo = (
        '%fused_reduce.3 (p0: f32[8]) -> f32[2] {\n'
        '  %p0 = f32[8]{0} parameter(0), metadata={scheduling_name="p0"}\n'
        '  %x.1 = f32[8]{0} xor(%p0, %p0), metadata={op_name="jit(f)/while/body/observe/stitch/jit(_normal)/xor"}\n'
        '  %x.2 = f32[8]{0} add(%x.1, %p0), metadata={op_name="jit(f)/while/body/observe/stitch/jit(_normal)/add"}\n'
        '  ROOT %r = f32[2]{0} reduce(%x.2), metadata={op_name="jit(f)/while/body/observe/stitch/reduce_max"}\n'
        '}\n\n'
        'ENTRY %main.1 (a: f32[8]) -> f32[2] {\n'
        '  %a = f32[8]{0} parameter(0)\n'
        '  %loop_reduce_fusion.2 = f32[2]{0} fusion(%a), kind=kLoop, calls=%fused_reduce.3, '
        'metadata={scheduling_name="loop_reduce_fusion.2"}\n'
        '  ROOT %dot.4 = f32[2]{0} dot(%loop_reduce_fusion.2), metadata={op_name="jit(f)/policy/dot_general"}\n'
        '}\n')
    (tmp_path / "module_1.jit_f.after_optimizations.txt").write_text(hlo)
    names = profile_scopes.hlo_op_names(str(tmp_path))
    assert names["loop_reduce_fusion.2"] == "jit(f)/while/body/observe/stitch/jit(_normal)"
    assert names["loop_reduce_fusion_2"] == names["loop_reduce_fusion.2"]
    assert profile_scopes.scope_of(names["loop_reduce_fusion.2"], ["observe", "stitch", "policy"]) == "stitch"
    assert names["dot.4"] == "jit(f)/policy/dot_general" and "a" not in names
    sys.modules.pop("profile_scopes", None)
