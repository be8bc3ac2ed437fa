"""File one training run archive brought back by `bash bench/gpu.sh train` into the repository, right away.

    python bench/gpu_keep.py ARCHIVE.tgz RESULT_DIR [--runs-dir runs/paper] [--export POLICY_DIR]

ARCHIVE is one `$OUT/<name>.tgz` of the train task (the run folder with its newest checkpoint, `log.jsonl`,
`config.yaml`, `summary.json`, `train.log`, `policy/`). Two things happen:

1. The run folder replaces `<runs-dir>/<name>` (the previous one is kept as `<name>.prev` until the next call), so
   the next device call can carry it and resume.
2. What is small enough for git goes into RESULT_DIR (e.g. `bench/results/paper_<date>/<name>_<from>-<to>`):
   `log.jsonl` gets the rows this call added (after RESULT_DIR's last row; in a new RESULT_DIR, after the
   iteration the call resumed from), the console becomes the next `train_chunk<k>.log`, `summary.json` is the
   newest, `config.yaml` is copied once and must stay the same. `--export` also copies `policy/` there.

The checkpoint (Adam's moments, ~6 MB at the paper's size) stays out of git; the run goes on from the export with
`--init POLICY_DIR --continue-schedule` if it is lost (docs/TRAINING.md, "Run folders"). Commit RESULT_DIR (and the
export) after each call: the command printed at the end.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tarfile
import tempfile

RESUMED = re.compile(r"\[train\] resumed \S+ at iteration (\d+)")


class KeepError(Exception):
    """A bad archive or a result folder that does not belong to the run, named in the message."""


def _rows(folder: str) -> list[dict]:
    """The log rows of folder/log.jsonl ([] if missing): `trainer.read_log`, its refusal as a KeepError."""
    from panodp_mjx.errors import FileFormatError
    from panodp_mjx.learn import trainer
    try:
        return trainer.read_log(folder)
    except FileFormatError as e:
        raise KeepError(str(e)) from None


def _unpack(archive: str, tmp: str) -> str:
    """Extract the archive into tmp; the one run folder in it, checked to hold what a train-task archive holds."""
    if not os.path.isfile(archive):
        raise KeepError(f"{archive}: no such file")
    try:
        with tarfile.open(archive, "r:gz") as t:
            # the "data" filter (no absolute paths, links out of tmp or device files) where Python has it (>= 3.11.4)
            t.extractall(tmp, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    except (tarfile.TarError, OSError, EOFError) as e:
        raise KeepError(f"{archive}: not a readable .tgz ({e})") from None
    tops = os.listdir(tmp)
    if len(tops) != 1 or not os.path.isdir(os.path.join(tmp, tops[0])):
        raise KeepError(f"{archive}: expected one run folder at the top, found {sorted(tops)}")
    run = os.path.join(tmp, tops[0])
    have = set(os.listdir(run))
    missing = [f for f in ("log.jsonl", "config.yaml", "train.log") if f not in have]
    if missing:
        raise KeepError(f"{archive}: the run folder {tops[0]}/ lacks {', '.join(missing)} (has: {', '.join(sorted(have))})")
    if not any(f.startswith("ckpt_") for f in have):
        raise KeepError(f"{archive}: the run folder {tops[0]}/ holds no checkpoint (ckpt_<step>)")
    return run


def keep(archive: str, result_dir: str, runs_dir: str = "runs/paper", export: str | None = None) -> dict:
    """File the archive (module docstring). Returns what was done: name, rows added, their iterations, chunk file.
    Nothing is written anywhere before every check has passed."""
    from panodp_mjx import jsonio
    with tempfile.TemporaryDirectory() as tmp:
        run = _unpack(archive, tmp)
        name = os.path.basename(run)
        console = open(os.path.join(run, "train.log")).read()
        rows = _rows(run)
        if not rows:
            raise KeepError(f"{archive}: {name}/log.jsonl has no rows")
        kept_log = os.path.join(result_dir, "log.jsonl")
        kept = _rows(result_dir)
        m = RESUMED.search(console)
        after = kept[-1]["iter"] if kept else (int(m.group(1)) if m else 0)
        new = [r for r in rows if r["iter"] > after]
        if not new:
            raise KeepError(f"{archive}: no log rows after iteration {after} (the archive's last: {rows[-1]['iter']}); "
                            f"already filed in {result_dir}?")
        cfg = open(os.path.join(run, "config.yaml")).read()
        kept_cfg = os.path.join(result_dir, "config.yaml")
        if os.path.isfile(kept_cfg) and open(kept_cfg).read() != cfg:
            raise KeepError(f"{kept_cfg}: differs from {name}/config.yaml in {archive}: another run's result folder")
        if export is not None and not os.path.isfile(os.path.join(run, "policy", "meta.json")):
            raise KeepError(f"{archive}: --export {export}: {name}/policy/meta.json is missing")
        # every check passed: write
        os.makedirs(result_dir, exist_ok=True)
        with open(kept_log, "a") as f:
            f.writelines(jsonio.dumps(r) + "\n" for r in new)  # as the trainer writes them
        k = 1
        while os.path.exists(os.path.join(result_dir, f"train_chunk{k}.log")):
            k += 1
        chunk = os.path.join(result_dir, f"train_chunk{k}.log")
        shutil.copyfile(os.path.join(run, "train.log"), chunk)
        if not os.path.isfile(kept_cfg):
            shutil.copyfile(os.path.join(run, "config.yaml"), kept_cfg)
        if os.path.isfile(os.path.join(run, "summary.json")):
            shutil.copyfile(os.path.join(run, "summary.json"), os.path.join(result_dir, "summary.json"))
        if export is not None:
            if os.path.isdir(export):
                shutil.rmtree(export)
            shutil.copytree(os.path.join(run, "policy"), export)
        os.makedirs(runs_dir, exist_ok=True)
        dest, prev = os.path.join(runs_dir, name), os.path.join(runs_dir, name + ".prev")
        if os.path.isdir(dest):
            if os.path.isdir(prev):
                shutil.rmtree(prev)
            os.rename(dest, prev)
        shutil.move(run, dest)
    return {"name": name, "rows": len(new), "from": new[0]["iter"], "to": new[-1]["iter"], "chunk": chunk,
            "run_dir": dest}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("archive", help="one <name>.tgz of the train task")
    ap.add_argument("result_dir", help="where its small files go, e.g. bench/results/paper_<date>/<name>_<from>-<to>")
    ap.add_argument("--runs-dir", default="runs/paper", help="where the run folder goes (default runs/paper)")
    ap.add_argument("--export", help="also copy the run's policy/ export to this folder (replaced)")
    a = ap.parse_args(argv)
    try:
        done = keep(a.archive, a.result_dir, a.runs_dir, a.export)
    except KeepError as e:
        print(f"gpu_keep: {e}", file=sys.stderr)
        return 2
    paths = " ".join(p for p in (a.result_dir, a.export) if p)
    print(f"{done['name']}: {done['rows']} log rows (iterations {done['from']}-{done['to']}) into "
          f"{a.result_dir}/log.jsonl, console {done['chunk']}; run folder {done['run_dir']}\n"
          f"now: git add {paths} && git commit -m '{done['name']} to {done['to']}'")
    return 0


if __name__ == "__main__":
    sys.exit(main())
