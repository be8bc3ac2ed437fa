"""Benchmark scripts run end to end at toy sizes (CPU, ~15 s); their numbers are only meaningful on a GPU."""

from __future__ import annotations

import json
import os
import sys

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench")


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
    sys.modules.pop("compare_runs", None)
