"""Reproducible installs (issue 19): requirements.lock pins every dependency inside pyproject.toml's ranges, the GPU
wheel list pins the same versions, and results record the versions they were made with."""

import os
import re
import tomllib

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


def test_results_record_package_versions():
    from importlib import metadata
    v = provenance.versions()
    assert {"jax", "mujoco", "mujoco-mjx", "flax", "python"} <= set(v)
    assert v["mujoco-mjx"] == metadata.version("mujoco-mjx") and v["jax"] == metadata.version("jax")
