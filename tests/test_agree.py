"""panodp_mjx.studies.agree: cell-by-cell comparison of two stress result directories, on hand-made run files."""

import json

import pytest

from panodp_mjx.sim.metrics import METRIC_KEYS
from panodp_mjx.studies import agree, stress


def _run(d, method, key, sr_maps, cr=0.1):
    maps = [{"sr": s, "cr": cr, "mfct": 10.0, "arrival": s, "arrival_safe": s, "speed": 1.0} for s in sr_maps]
    mean = {k: sum(m[k] for m in maps) / len(maps) for k in METRIC_KEYS}
    std = {k: (sum((m[k] - mean[k]) ** 2 for m in maps) / len(maps)) ** 0.5 for k in METRIC_KEYS}
    stress._write_json({"method": method, "maps": maps, "mean": mean, "std": std, "device": "test"},
                       str(d / "runs" / f"{method}__{key}.json"))


def test_compare_differences_spread_and_missing(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "dcbf", "N64_rho1_vrand", [0.90, 0.90, 0.90])   # no spread on A ...
    _run(b, "dcbf", "N64_rho1_vrand", [0.94, 0.96, 0.95])   # ... B: +5 pp, spread 0.8 pp -> outside
    _run(a, "goal", "N64_rho1_vrand", [0.00, 0.10, 0.20])   # spread 8.2 pp
    _run(b, "goal", "N64_rho1_vrand", [0.05, 0.10, 0.15])   # same mean -> within
    _run(a, "goal", "N128_rho1_vrand", [0.5, 0.5, 0.5])     # only in A
    cells, missing = agree.compare(str(a), str(b), "sr", protocol="v1")  # hand-made files: no signature = v1
    by = {(c.method, c.config): c for c in cells}
    assert set(by) == {("dcbf", "N64_rho1_vrand"), ("goal", "N64_rho1_vrand")}
    d = by["dcbf", "N64_rho1_vrand"]
    assert d.diff == pytest.approx(5.0) and not d.within_spread
    g = by["goal", "N64_rho1_vrand"]
    assert g.diff == pytest.approx(0.0) and g.within_spread
    assert missing == {"only_a": ["goal__N128_rho1_vrand"], "only_b": [], "other_params": []}
    s = agree.summarize(cells)["all"]
    assert (s["cells"], s["within_spread"]) == (2, 1)
    assert s["mean_abs_diff"] == pytest.approx(2.5) and s["max_abs_diff"] == pytest.approx(5.0)
    md = agree.render_markdown(cells, missing, str(a), str(b))
    assert "| dcbf | 1 | 5.00 | +5.00 | 5.00 (N64_rho1_vrand) | 0 / 1 |" in md
    assert "goal__N128_rho1_vrand" in md
    # CR is compared unscaled
    cr_cells, _ = agree.compare(str(a), str(b), "cr", protocol="v1")
    assert all(c.diff == pytest.approx(0.0) for c in cr_cells)


def test_cli_errors_and_json(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "dcbf", "N64_rho1_vrand", [0.9])
    _run(b, "dcbf", "N64_rho1_vrand", [0.8])
    assert agree.main([str(a), str(tmp_path / "nope")]) == 2
    assert "no runs/ folder" in capsys.readouterr().err
    assert agree.main([str(a), str(b), "--metric", "xx"]) == 2
    assert "choose from" in capsys.readouterr().err
    assert agree.main([str(a), str(b), "--json"]) == 1  # the default protocol (paper): no cell
    assert "no cell of protocol paper" in capsys.readouterr().err
    assert agree.main([str(a), str(b), "--json", "--protocol", "v1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["all"]["mean_diff"] == pytest.approx(-10.0)


def test_cells_of_other_planner_parameters_are_not_compared(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "dcbf", "N64_rho1_vrand", [0.9])
    _run(b, "dcbf", "N64_rho1_vrand", [0.8])
    _run(a, "goal", "N64_rho1_vrand", [0.1])
    _run(b, "goal", "N64_rho1_vrand", [0.2])
    f = b / "runs" / "dcbf__N64_rho1_vrand.json"
    r = json.loads(f.read_text())
    r["signature"] = {"planner": "0123456789ab"}
    f.write_text(json.dumps(r))
    cells, missing = agree.compare(str(a), str(b), "sr", protocol="v1")
    assert [c.method for c in cells] == ["goal"] and missing["other_params"] == ["dcbf__N64_rho1_vrand"]
    assert "other weights or planner parameters" in agree.render_markdown(cells, missing, str(a), str(b), "sr")
