"""Device time per named scope of one jitted step: a profiler trace joined with XLA's optimized HLO.

A GPU trace names each kernel by its HLO instruction (`hlo_op`), not by the `jax.named_scope` it came from; the
scope lives in that instruction's `metadata={op_name="jit(train_step)/.../physics/..."}` in the optimized HLO,
which XLA writes when run with

    XLA_FLAGS="--xla_dump_to=DUMP --xla_dump_hlo_as_text --xla_dump_hlo_module_re=train_step"

`scope_times(trace_dir, dump_dir, parts)` sums the device events' durations by the innermost of `parts` on their
op_name path (backward ops carry their forward scope: `transpose(jvp(physics))`), and splits each part into forward
and backward (`transpose(` in the path). Without a dump it falls back to matching the event text itself.

    python bench/profile_scopes.py TRACE_DIR DUMP_DIR [--parts a,b,c] [--json OUT]
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re

_INSTR = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=.*?metadata=\{[^}]*op_name=\"([^\"]*)\"")
_ANY = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=")
_CALLS = re.compile(r"calls=%?([\w.\-]+)")
_COMP = re.compile(r"^(?:ENTRY\s+)?%?([\w.\-]+)\s*\(.*\{\s*$")


def hlo_op_names(dump_dir: str, module_re: str = "") -> dict:
    """{instruction name: op_name} from the optimized-HLO text files under dump_dir (module names matching
    module_re); names are indexed as written and with '.' and '-' replaced by '_' (kernel names).

    A fusion whose own line carries no op_name (XLA often keeps only a scheduling name) gets the most common scope
    path (op_name without its last primitive) of the instructions of the computation it calls."""
    out, calls, comp_ops = {}, {}, collections.defaultdict(collections.Counter)
    files = [f for f in glob.glob(os.path.join(dump_dir, "*after_optimizations.txt"))
             if re.search(module_re, os.path.basename(f))]
    for f in files:
        comp = None
        with open(f) as fh:
            for line in fh:
                c = _COMP.match(line)
                if c and "=" not in line.split("(", 1)[0]:
                    comp = c.group(1)
                    continue
                m = _INSTR.match(line)
                if m:
                    name, op = m.groups()
                    out.setdefault(name, op)
                    if comp is not None:
                        comp_ops[comp][op.rsplit("/", 1)[0]] += 1
                    continue
                a, k = _ANY.match(line), _CALLS.search(line)
                if a and k:
                    calls.setdefault(a.group(1), k.group(1))
    for name, comp in calls.items():
        if name not in out and comp_ops.get(comp):
            out[name] = comp_ops[comp].most_common(1)[0][0]
    for name in list(out):
        out.setdefault(re.sub(r"[.\-]", "_", name), out[name])
    return out


def _events(trace_dir: str):
    """(events with a duration, {pid: process name}, {(pid, tid): thread name}) of the Perfetto trace(s)."""
    files = (glob.glob(os.path.join(trace_dir, "**", "perfetto_trace.json.gz"), recursive=True)
             or glob.glob(os.path.join(trace_dir, "**", "*.trace.json.gz"), recursive=True))
    if not files:
        raise SystemExit(f"{trace_dir}: no perfetto_trace.json.gz / *.trace.json.gz found")
    events, procs, threads = [], {}, {}
    for f in files:
        with gzip.open(f, "rt") as fh:
            data = json.load(fh)
        data = data.get("traceEvents", data) if isinstance(data, dict) else data
        for e in data:
            ph = e.get("ph")
            if ph == "M" and e.get("name") == "process_name":
                procs[e.get("pid")] = str(e.get("args", {}).get("name", ""))
            elif ph == "M" and e.get("name") == "thread_name":
                threads[(e.get("pid"), e.get("tid"))] = str(e.get("args", {}).get("name", ""))
            elif ph == "X" and "dur" in e and not str(e.get("name", "")).startswith("$"):
                events.append(e)
    return events, procs, threads


def device_events(trace_dir: str):
    """The kernel events of the trace and a summary of where they came from: on a GPU the events of the device
    processes' stream lines (not the aggregated "XLA Ops" / "XLA Modules" lines); on the CPU the events carrying
    an `hlo_op` (the thunk executor's)."""
    events, procs, threads = _events(trace_dir)
    gpu_pids = {p for p, n in procs.items() if "GPU" in n or "/device:" in n}
    lines = collections.Counter()
    for e in events:
        lines[(procs.get(e.get("pid"), "?"), threads.get((e.get("pid"), e.get("tid")), "?"))] += 1
    if gpu_pids:
        skip = ("XLA Ops", "XLA Modules", "Steps", "XLA TraceMe", "Framework")
        chosen = [e for e in events if e.get("pid") in gpu_pids
                  and not any(s in threads.get((e.get("pid"), e.get("tid")), "") for s in skip)]
    else:
        chosen = [e for e in events if "hlo_op" in e.get("args", {})]
    return chosen, {f"{p} | {t}": n for (p, t), n in lines.most_common(20)}


def scope_of(op_name: str, parts) -> str | None:
    """The innermost of `parts` on a '/'-separated op_name path (a segment may wrap it: transpose(jvp(physics)))."""
    best, pos = None, -1
    for p in parts:
        for m in re.finditer(rf"(?<![\w]){re.escape(p)}(?![\w])", op_name):
            if m.start() > pos:
                best, pos = p, m.start()
    return best


def scope_times(trace_dir: str, dump_dir: str | None, parts, top: int = 15) -> dict:
    """Device ms per part ("other" for the rest), forward / backward, and the largest unattributed ops."""
    names = hlo_op_names(dump_dir) if dump_dir else {}
    events, lines = device_events(trace_dir)
    fwd, bwd, other, unmapped = collections.Counter(), collections.Counter(), collections.Counter(), 0
    per_op, op_path = collections.Counter(), {}
    for e in events:
        args = e.get("args", {})
        op = str(args.get("hlo_op") or e.get("name", ""))
        path = names.get(op) or names.get(re.sub(r"[.\-]", "_", op))
        if path is None:
            unmapped += 1
            path = f"{e.get('name', '')} {json.dumps(args)}" if not names else ""
        part = scope_of(path, parts) or "other"
        ms = e["dur"] / 1e3
        per_op[op] += ms
        op_path[op] = path[-160:]
        (bwd if "transpose(" in path else fwd)[part] += ms
        if part == "other":
            other[(path or op)[-90:]] += ms
    total = fwd + bwd
    return {"total_ms": sum(total.values()), "parts_ms": dict(total.most_common()), "forward_ms": dict(fwd),
            "backward_ms": dict(bwd), "events": len(events), "unmapped_events": unmapped, "mapped_names": len(names),
            "other_top_ms": dict(other.most_common(top)), "trace_lines": lines,
            "ops_top": [(op, round(ms, 3), op_path[op]) for op, ms in per_op.most_common(300)]}


def format_table(res: dict) -> str:
    rows = [f"| part | device ms | forward | backward | share |", "| --- | ---: | ---: | ---: | ---: |"]
    tot = res["total_ms"] or 1.0
    for k, v in res["parts_ms"].items():
        rows.append(f"| {k} | {v:.1f} | {res['forward_ms'].get(k, 0):.1f} | {res['backward_ms'].get(k, 0):.1f} | "
                    f"{100 * v / tot:.1f} % |")
    rows.append(f"| total | {res['total_ms']:.1f} | | | |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("trace_dir")
    p.add_argument("dump_dir", nargs="?")
    p.add_argument("--parts", default="sensing,stitch,observe,policy,physics,clearance,losses,optimizer")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    res = scope_times(a.trace_dir, a.dump_dir, a.parts.split(","))
    print(format_table(res))
    print("largest unattributed:", json.dumps(res["other_top_ms"], indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
