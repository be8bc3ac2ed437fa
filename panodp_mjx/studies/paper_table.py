"""The paper's stress-test table (its `table_threepanel_round2_12cfg`: SR %, CR, MFCT s per method and
configuration), and our cells beside it with each row's mean |difference|.

The numbers are transcribed from the paper's LaTeX table (three panels, eight methods, twelve columns; panel (a)
N = 256 and panel (b) rho_obs = 1 are the same configuration and carry the same numbers there). They are the one
place the project holds them: the protocol calibration (docs/protocol/calibrate.py) and the comparison table
written by every stress sweep (`paper_comparison.md`) read them from here.
"""

from __future__ import annotations

from typing import Mapping, Sequence

from panodp_mjx.studies import tables

# (SR %, CR, MFCT s) by configuration key (studies/stress.py RunConfig.key) and method.
PAPER_STRESS: dict[str, dict[str, tuple[float, float, float]]] = {
    # (a) scale, rho_obs = 1, random speeds
    "N64_rho1_vrand": {"panodp": (84.4, 0.27, 16.8), "dcbf": (82.8, 0.30, 9.1), "ramft": (86.5, 0.24, 10.3),
                       "cbfaf": (67.7, 0.60, 7.7), "hilcbf": (67.2, 0.52, 6.3), "dwa": (62.0, 0.65, 3.9),
                       "apf": (39.6, 2.14, 2.5), "dpd": (50.0, 0.98, 4.1)},
    "N128_rho1_vrand": {"panodp": (80.7, 0.38, 32.5), "dcbf": (78.1, 0.43, 19.9), "ramft": (74.7, 0.46, 27.4),
                        "cbfaf": (66.9, 0.61, 17.0), "hilcbf": (51.8, 1.30, 16.8), "dwa": (60.2, 0.73, 5.9),
                        "apf": (22.7, 3.72, 3.0), "dpd": (51.8, 1.01, 7.7)},
    "N256_rho1_vrand": {"panodp": (80.6, 0.80, 37.5), "dcbf": (78.6, 0.76, 25.0), "ramft": (74.2, 0.83, 31.3),
                        "cbfaf": (67.7, 1.04, 24.9), "hilcbf": (54.9, 2.14, 25.1), "dwa": (60.3, 1.28, 7.4),
                        "apf": (25.3, 2.42, 4.0), "dpd": (55.1, 1.68, 15.5)},
    "N512_rho1_vrand": {"panodp": (87.2, 0.88, 48.6), "dcbf": (84.4, 1.03, 40.4), "ramft": (79.4, 1.32, 33.6),
                        "cbfaf": (74.0, 1.81, 40.8), "hilcbf": (57.0, 5.16, 41.5), "dwa": (62.6, 2.50, 9.4),
                        "apf": (23.1, 6.49, 6.0), "dpd": (62.2, 3.05, 20.8)},
    # (b) density, N = 256, random speeds
    "N256_rho0.5_vrand": {"panodp": (80.5, 0.80, 36.6), "dcbf": (82.0, 0.72, 25.3), "ramft": (77.3, 0.73, 31.5),
                          "cbfaf": (75.3, 1.04, 23.4), "hilcbf": (62.2, 1.79, 26.1), "dwa": (63.3, 1.18, 7.7),
                          "apf": (32.8, 2.20, 4.4), "dpd": (58.1, 1.68, 13.4)},
    "N256_rho1.5_vrand": {"panodp": (83.6, 0.57, 36.7), "dcbf": (75.8, 0.87, 27.0), "ramft": (73.8, 0.87, 30.4),
                          "cbfaf": (62.4, 1.30, 23.7), "hilcbf": (50.8, 2.35, 24.6), "dwa": (59.4, 1.30, 6.9),
                          "apf": (20.8, 4.99, 3.8), "dpd": (53.6, 1.77, 15.0)},
    "N256_rho2_vrand": {"panodp": (79.6, 0.89, 40.1), "dcbf": (75.8, 0.88, 26.4), "ramft": (72.9, 0.87, 30.6),
                        "cbfaf": (63.9, 1.18, 23.4), "hilcbf": (50.4, 2.66, 24.4), "dwa": (59.4, 1.30, 6.9),
                        "apf": (22.5, 3.75, 3.6), "dpd": (58.3, 1.52, 13.4)},
    # (c) speed, N = 256, rho_obs = 1
    "N256_rho1_v0.75": {"panodp": (96.7, 0.23, 15.7), "dcbf": (91.3, 0.45, 42.5), "ramft": (83.6, 0.52, 36.8),
                        "cbfaf": (84.6, 0.49, 47.6), "hilcbf": (61.1, 4.07, 41.5), "dwa": (60.3, 1.28, 7.4),
                        "apf": (25.3, 2.42, 4.0), "dpd": (69.9, 1.42, 18.0)},
    "N256_rho1_v1.5": {"panodp": (86.1, 0.54, 40.8), "dcbf": (79.4, 0.87, 31.7), "ramft": (83.6, 0.52, 40.4),
                       "cbfaf": (66.0, 1.18, 30.8), "hilcbf": (52.7, 2.31, 29.7), "dwa": (60.3, 1.28, 7.4),
                       "apf": (25.3, 2.42, 4.0), "dpd": (56.2, 1.82, 20.3)},
    "N256_rho1_v2.25": {"panodp": (78.5, 0.91, 36.4), "dcbf": (75.8, 1.00, 22.9), "ramft": (80.7, 0.68, 28.5),
                        "cbfaf": (57.0, 1.65, 21.7), "hilcbf": (51.3, 2.09, 22.0), "dwa": (60.3, 1.40, 7.4),
                        "apf": (25.5, 2.65, 3.8), "dpd": (52.6, 2.04, 13.7)},
    "N256_rho1_v3": {"panodp": (76.6, 1.23, 27.3), "dcbf": (73.3, 1.32, 17.1), "ramft": (69.1, 1.46, 16.7),
                     "cbfaf": (51.8, 2.25, 15.5), "hilcbf": (49.7, 2.56, 15.4), "dwa": (60.4, 1.85, 7.2),
                     "apf": (25.5, 3.50, 3.8), "dpd": (44.5, 2.80, 10.6)},
}
PAPER_METRICS = tuple(m.key for m in tables.METRICS)  # ("sr", "cr", "mfct"): the order of each tuple above


def paper_cell(config_key: str, method: str) -> dict[str, float] | None:
    """{"sr": %, "cr": 1/s, "mfct": s} of the paper's table, or None (a configuration or method it does not have;
    `<planner>_tuned` rows compare with the planner's row)."""
    row = PAPER_STRESS.get(config_key, {}).get(method.removesuffix("_tuned"))
    return None if row is None else dict(zip(PAPER_METRICS, row))


def our_cell(result: Mapping | None) -> dict[str, float | None]:
    """{"sr": %, "cr", "mfct"} of one run file's means, scaled as the tables show them (`tables.cell`), None where
    missing or not finite."""
    return {m.key: tables.cell(result, m)[0] for m in tables.METRICS}


def row_differences(results: Mapping[str, Mapping], method: str, config_keys: Sequence[str]) -> dict[str, float | None]:
    """Mean |ours - paper| of one method over the configurations where both exist, per metric (SR in pp); None
    where no configuration has both."""
    diffs: dict[str, list[float]] = {k: [] for k in PAPER_METRICS}
    for key in config_keys:
        paper = paper_cell(key, method)
        if paper is None or key not in results:
            continue
        ours = our_cell(results[key])
        for k in PAPER_METRICS:
            if ours[k] is not None:
                diffs[k].append(abs(ours[k] - paper[k]))
    return {k: (sum(v) / len(v) if v else None) for k, v in diffs.items()}


def _fmt(v: float | None, decimals: int) -> str:
    return "–" if v is None else tables._fmt(v, decimals)


def render_comparison_markdown(results: Mapping[str, Mapping[str, Mapping]], methods: Sequence[str],
                               config_keys: Sequence[str]) -> str:
    """Per configuration a table `method | SR ours / paper | CR ours / paper | MFCT ours / paper`, then each row's
    mean |difference| over the configurations shown.

    Args:
      results: {method: {config key: run JSON}} (stress.load_results).
      methods: rows, in order; methods without any run file are left out.
      config_keys: configurations, in order; those without any run file are left out.
    """
    rows = [m for m in methods if m in results]
    keys = [k for k in config_keys if any(k in results[m] for m in rows)]
    dec = {m.key: m.decimals for m in tables.METRICS}
    out = []
    for key in keys:
        out += [f"**{key}**", "", "| Method | SR (%) ours | paper | CR ours | paper | MFCT (s) ours | paper |",
                "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for m in rows:
            if key not in results[m]:
                continue
            ours, paper = our_cell(results[m][key]), paper_cell(key, m) or {}
            cells = [f"{_fmt(ours[k], dec[k])} | {_fmt(paper.get(k), dec[k])}" for k in PAPER_METRICS]
            out.append(f"| {tables.METHOD_LABELS_MD.get(m, m)} | " + " | ".join(cells) + " |")
        out.append("")
    out += [f"**Mean |ours − paper| per row** over {', '.join(keys) or '–'} (configurations where both exist; "
            "`tuned` rows against the planner's paper row; SR in percentage points)", "",
            "| Method | SR (pp) | CR | MFCT (s) | cells |", "| --- | ---: | ---: | ---: | ---: |"]
    for m in rows:
        d = row_differences(results[m], m, keys)
        n = sum(1 for k in keys if k in results[m] and paper_cell(k, m) is not None)
        out.append(f"| {tables.METHOD_LABELS_MD.get(m, m)} | {_fmt(d['sr'], 1)} | {_fmt(d['cr'], 2)} | "
                   f"{_fmt(d['mfct'], 1)} | {n} |")
    return "\n".join(out) + "\n"
