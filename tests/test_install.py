"""Reproducible installs: requirements.lock pins every dependency inside pyproject.toml's ranges, the GPU
wheel list pins the same versions, and results record the versions they were made with. The front door: the wheel
holds only panodp_mjx with its data and runs `panodp eval` / `panodp train` from another folder without the
checkout (built and installed offline; the two runs are toy-sized, about a minute each)."""

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile

import pytest
from packaging.requirements import Requirement

from panodp_mjx import provenance

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _lock() -> dict:
    pins = {}
    for line in open(os.path.join(ROOT, "requirements.lock")):
        line = line.strip()
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"requirements.lock: {line!r} is not an exact pin name==version"
            pins[name.lower().replace("_", "-")] = version
    return pins


def test_lock_pins_every_dependency_inside_its_range():
    project = tomllib.load(open(os.path.join(ROOT, "pyproject.toml"), "rb"))["project"]
    pins = _lock()
    for spec in project["dependencies"] + project["optional-dependencies"]["test"]:
        req = Requirement(spec)
        name = req.name.lower()
        assert name in pins, f"{name} has no pin in requirements.lock"
        assert req.specifier.contains(pins[name]), f"{name}=={pins[name]} outside pyproject's {req.specifier}"


def test_gpu_wheels_pin_the_locked_versions():
    text = open(os.path.join(ROOT, "bench", "gpu_wheels.sh")).read()
    pinned = {m.group(1).lower(): m.group(2) for m in re.finditer(r"([A-Za-z0-9_.-]+)==([0-9][^\s\\]*)", text)}
    assert {"mujoco", "mujoco-core", "mujoco-mjx", "flax"} <= set(pinned)
    pins = _lock()
    for name, version in pinned.items():
        assert pins.get(name) == version, f"bench/gpu_wheels.sh pins {name}=={version}, requirements.lock " \
                                          f"{pins.get(name)}"


def test_tree_leaves_room_for_the_gpu_wheels():
    """A GPU call carries the tracked tree plus bench/gpu_wheels.sh's wheels (~17 MB), under 64 MiB in all: the
    tracked files must leave that room (git-tracked bytes, so a clean clone measures what the device copies)."""
    if not os.path.isdir(os.path.join(ROOT, ".git")) or shutil.which("git") is None:
        pytest.skip("not a git checkout")
    names = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout.split(b"\0")
    sizes = sorted(((os.path.getsize(os.path.join(ROOT, n.decode())), n.decode()) for n in names
                    if n and os.path.isfile(os.path.join(ROOT, n.decode()))), reverse=True)
    total, big, budget = sum(b for b, _ in sizes), sizes[:5], (64 - 20) * 2**20
    assert total <= budget, f"tracked files {total / 2**20:.1f} MiB > {budget / 2**20:.0f} MiB (64 MiB minus ~20 MiB " \
                            f"of GPU wheels); largest: {big}"


def test_gpu_train_log_keeps_the_last_progress_bar_only():
    """bench/gpu.sh's train task files each run's console without tqdm's redraws (a 9-minute chunk writes ~1 000):
    its awk filter keeps the last bar before every other line and at the end, and every other line as it is."""
    if shutil.which("awk") is None:
        pytest.skip("no awk")
    text = open(os.path.join(ROOT, "bench", "gpu.sh")).read()
    bars = re.search(r"^BARS='(.*)'$", text, re.M).group(1)
    log = "\n".join(["[train] start", "run:  1%|   | 10/5000 [00:05<40:00,  2.0it/s]",
                     "run:  2%|   | 20/5000 [00:10<39:00,  2.1it/s, loss=0.3, succ=0.9]", "",
                     "[train] resumed", "run: 60%|██ | 3003/5000 [08:36<18:30,  1.80it/s, loss=0.23]",
                     "[train] stopped at iteration 3003", "run: 61%|██ | 3004/5000 [08:37<18:29,  1.80it/s]"]) + "\n"
    out = subprocess.run(["awk", bars], input=log, capture_output=True, text=True, check=True).stdout.splitlines()
    assert out == ["[train] start", "run:  2%|   | 20/5000 [00:10<39:00,  2.1it/s, loss=0.3, succ=0.9]",
                   "[train] resumed", "run: 60%|██ | 3003/5000 [08:36<18:30,  1.80it/s, loss=0.23]",
                   "[train] stopped at iteration 3003", "run: 61%|██ | 3004/5000 [08:37<18:29,  1.80it/s]"]


def test_results_record_package_versions():
    from importlib import metadata
    v = provenance.versions()
    assert {"jax", "mujoco", "mujoco-mjx", "flax", "python"} <= set(v)
    assert v["mujoco-mjx"] == metadata.version("mujoco-mjx") and v["jax"] == metadata.version("jax")


# ---------------------------------------------------------------------------------------------------------------
# The front door: only panodp_mjx is installed, with its data (shipped policies, MJCF files, named configs), and a
# wheel works from any folder, without the checkout.

WHEEL_SOURCES = ("pyproject.toml", "README.md", "panodp_mjx", "assets", os.path.join("train", "configs"))
# Toy-sized runs of the installed console script (about a minute each on two CPU cores).
EVAL_ARGV = ["eval", "--controller", "panodp", "--agents", "4", "--density", "0.5", "--maps", "1", "--episode-s", "2",
             "--camera-width", "16", "--quiet", "--json", "out.json"]
TRAIN_ARGV = ["train", "--config", "tiny", "--iters", "1", "--out", "run", "--no-tensorboard", "--set", "horizon=2",
              "--set", "sensor.width=8", "--set", "sensor.height=8", "--set", "max_obstacles=2"]
# Runs the wheel's `panodp` entry point under `python -I -S`: no PYTHONPATH, no cwd, no .pth files (so no editable
# install of a checkout), only the wheel's folder and the interpreter's site-packages (the dependencies) on sys.path.
_CHILD = """
import json, os, sys
target, *paths = sys.argv[1].split(os.pathsep)
sys.path[:0] = [target, *paths]
import importlib.metadata as md
dist = md.distribution("panodp-mjx")
(entry,) = [e for e in dist.entry_points if e.group == "console_scripts" and e.name == "panodp"]
sys.argv = ["panodp", *sys.argv[2:]]
try:
    rc = entry.load()()
finally:
    from panodp_mjx import resources
    from panodp_mjx.policy import controller as policy_controller
    mods = {n: getattr(m, "__file__", None) for n, m in list(sys.modules.items())}
    print("CHILD" + json.dumps({
        "dist": str(dist._path), "entry": entry.value, "assets": resources.assets_dir(),
        "configs": resources.config_dir(), "policies": policy_controller.ASSETS,
        "package_files": sorted({f for n, f in mods.items() if n.split(".")[0] == "panodp_mjx" and f}),
        "drivers": sorted(n for n in mods if n.split(".")[0] in ("eval", "train"))}))
sys.exit(rc)
"""


def _setuptools_config() -> dict:
    return tomllib.load(open(os.path.join(ROOT, "pyproject.toml"), "rb"))["tool"]["setuptools"]


def test_pyproject_installs_only_panodp_mjx_and_its_data():
    from panodp_mjx import resources
    cfg = _setuptools_config()
    code = {os.path.relpath(folder, ROOT).replace(os.sep, ".")
            for folder, _, files in os.walk(os.path.join(ROOT, "panodp_mjx")) if "__init__.py" in files}
    data = {f"panodp_mjx.{name}": "/".join(parts) for name, parts in resources.CHECKOUT_DIRS.items()}
    assert cfg["package-dir"] == data, "pyproject's package-dir and resources.CHECKOUT_DIRS disagree"
    assert set(cfg["packages"]) == code | set(data), "pyproject's packages list is not panodp_mjx's sub-packages"
    assert all(p.split(".")[0] == "panodp_mjx" for p in cfg["packages"])
    for pkg, folder in data.items():
        assert os.path.isdir(os.path.join(ROOT, folder)) and cfg["package-data"][pkg]


def test_package_data_resolves_in_the_checkout():
    from panodp_mjx import resources
    from panodp_mjx.policy import controller as policy_controller
    from panodp_mjx.learn import trainer
    assert os.path.isfile(os.path.join(resources.shipped_policy_dir("panodp"), "params.msgpack"))
    assert os.path.isfile(os.path.join(resources.assets_dir(), "quadrotor.xml"))
    assert os.path.isfile(os.path.join(resources.config_dir(), "tiny.yaml"))
    assert policy_controller.ASSETS == os.path.join(resources.assets_dir(), "policies")
    assert trainer.CONFIG_DIR == resources.config_dir() and "panodp" in trainer.available_configs()


def _build_backend_missing() -> str | None:
    try:
        if importlib.util.find_spec("setuptools.command.bdist_wheel") or importlib.util.find_spec("wheel"):
            return None
    except ImportError:
        pass
    return "building a wheel offline needs setuptools >= 70.1 (or the `wheel` package): pip install -e '.[test]'"


@pytest.fixture(scope="module")
def installed_wheel(tmp_path_factory):
    """(wheel file, install folder): the wheel built from a copy of the checkout (so no build/ or egg-info lands in
    it), installed with pip --target; no network (--no-index, --no-build-isolation)."""
    reason = _build_backend_missing()
    if reason:
        pytest.skip(reason)
    base = tmp_path_factory.mktemp("wheel")
    src, dist, target = base / "src", base / "dist", base / "site"
    for rel in WHEEL_SOURCES:
        dst = src / rel
        if os.path.isdir(os.path.join(ROOT, rel)):
            shutil.copytree(os.path.join(ROOT, rel), dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(os.path.join(ROOT, rel), dst)
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1", "PIP_NO_INDEX": "1"}
    pip = [sys.executable, "-m", "pip"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(dist), str(src)],
                   check=True, env=env, capture_output=True)
    (wheel,) = dist.glob("panodp_mjx-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--no-index", "-q", "--target", str(target), str(wheel)],
                   check=True, env=env, capture_output=True)
    return wheel, target


def test_wheel_holds_only_the_package_and_its_data(installed_wheel):
    names = zipfile.ZipFile(installed_wheel[0]).namelist()
    assert {n.split("/")[0] for n in names} == {"panodp_mjx", "panodp_mjx-0.1.0.dist-info"}
    from panodp_mjx import resources
    shipped = [f"panodp_mjx/assets/policies/{d}/{f}" for d in resources.SHIPPED_POLICIES.values()
               for f in ("params.msgpack", "meta.json")]
    for need in (*shipped, "panodp_mjx/assets/policies/cpu_1050/panodp/params.msgpack",
                 "panodp_mjx/assets/quadrotor.xml", "panodp_mjx/configs/tiny.yaml", "panodp_mjx/configs/panodp.yaml",
                 "panodp_mjx/studies/stress.py", "panodp_mjx/learn/trainer.py",
                 "panodp_mjx/sim/env.py", "panodp_mjx/policy/network.py", "panodp_mjx/learn/training.py"):
        assert need in names, f"the wheel lacks {need}"


def _run_installed(installed_wheel, cwd, argv) -> tuple[dict, str]:
    target = str(installed_wheel[1])
    deps = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["JAX_PLATFORMS"] = "cpu"
    p = subprocess.run([sys.executable, "-I", "-S", "-c", _CHILD, os.pathsep.join([target, *deps]), *argv],
                       cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("CHILD")]
    assert p.returncode == 0 and lines, f"panodp {argv[0]} from the wheel failed (rc {p.returncode}):\n" \
                                        f"{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    seen = json.loads(lines[-1][len("CHILD"):])
    # The wheel's code and data, nothing of a checkout (this one, or an editable install of another).
    assert seen["dist"].startswith(target) and seen["entry"] == "panodp_mjx.cli:main"
    assert seen["package_files"] and all(f.startswith(target) for f in seen["package_files"]), seen["package_files"]
    assert all(seen[k].startswith(target) for k in ("assets", "configs", "policies")), seen
    assert not seen["drivers"], f"the installed package imported {seen['drivers']}"
    return seen, p.stdout


@pytest.mark.slow
def test_installed_wheel_evaluates_the_shipped_policy_outside_the_checkout(installed_wheel, tmp_path):
    _, out = _run_installed(installed_wheel, tmp_path, EVAL_ARGV)
    assert "controller=panodp" in out and "mean" in out
    result = json.load(open(tmp_path / "out.json"))
    assert len(result["maps"]) == 1 and 0.0 <= result["mean"]["sr"] <= 1.0


@pytest.mark.slow
def test_installed_wheel_trains_a_named_config_outside_the_checkout(installed_wheel, tmp_path):
    _run_installed(installed_wheel, tmp_path, TRAIN_ARGV)
    run = tmp_path / "run"
    assert (run / "policy" / "meta.json").is_file() and (run / "config.yaml").is_file()
    assert len((run / "log.jsonl").read_text().splitlines()) == 1


def test_make_demo_runs_the_default_policy():
    from panodp_mjx import resources
    make = open(os.path.join(ROOT, "Makefile")).read()
    assert f"test -f assets/policies/{resources.DEFAULT_POLICIES['panodp']}/meta.json" in make
