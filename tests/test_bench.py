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
