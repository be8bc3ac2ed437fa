"""Suite-wide pytest hooks: tests marked `gpu` run only where JAX's default backend is a GPU; one persistent JAX
compilation cache per test session."""

from __future__ import annotations

import os
import shutil
import tempfile

import jax
import pytest

# A persistent compilation cache in a fresh folder per session (removed at the end): tests that compile the same
# computation (the same rollout shapes in several files, the training step in tiny_run and its SIGKILL child, CLI
# subprocesses) compile it once. Fresh per session, so no test ever reads a compile of another checkout or version.
# The environment variable reaches subprocesses started by tests. PANODP_TEST_JAX_CACHE=0 turns it off.
_CACHE_DIR = None
if os.environ.get("PANODP_TEST_JAX_CACHE", "1") != "0" and jax.config.jax_compilation_cache_dir is None:
    _CACHE_DIR = tempfile.mkdtemp(prefix="panodp_test_jax_cache_")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE_DIR
    jax.config.update("jax_compilation_cache_dir", _CACHE_DIR)


def pytest_sessionfinish(session, exitstatus):
    if _CACHE_DIR is not None:
        shutil.rmtree(_CACHE_DIR, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    if jax.default_backend() == "gpu":
        return
    skip = pytest.mark.skip(reason=f"needs a GPU (JAX default backend is {jax.default_backend()!r})")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)
