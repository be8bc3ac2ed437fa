"""Silences MJX's start-up probe for NVIDIA Warp ("Failed to import warp: ..."), not the user's concern here.

`mujoco.mjx.warp` prints two such lines at import when the optional `warp` package is absent; this project runs
MJX's JAX implementation only. `install()` adds an import hook that runs that one module with its output captured
and passes on anything else it prints. It imports nothing itself (MJX still loads only when first used).
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import io
import sys

MODULE = "mujoco.mjx.warp"
_QUIET_PREFIXES = ("Failed to import warp:", "Failed to import mujoco_warp:")


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != MODULE:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            buf = io.StringIO()
            try:
                with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
                    run(module)
            finally:
                rest = [line for line in buf.getvalue().splitlines() if not line.startswith(_QUIET_PREFIXES)]
                if rest:
                    print("\n".join(rest), file=sys.stderr)

        spec.loader.exec_module = exec_module
        return spec


def install() -> None:
    """Adds the hook once (before MJX is imported; no effect if it already was)."""
    if MODULE not in sys.modules and not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
