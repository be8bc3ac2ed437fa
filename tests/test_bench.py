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
