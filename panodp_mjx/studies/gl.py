"""Offscreen OpenGL for `panodp render`: MUJOCO_GL defaults to EGL on a headless Linux machine, and a probe says
whether a backend works.

Importing this module before `mujoco` is first imported sets MUJOCO_GL=egl (Mesa llvmpipe on the CPU) when there is
no display and MUJOCO_GL is unset; MuJoCo reads the variable once, when it is imported.
"""

from __future__ import annotations

import os
import subprocess
import sys

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless: EGL (Mesa llvmpipe on the CPU)

GL_HELP = ("Offscreen rendering needs an OpenGL backend: MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 "
           "libgl1 libgl1-mesa-dri) or MUJOCO_GL=osmesa (libosmesa6).")


def gl_backend_available(backend: str | None = None, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Whether a tiny offscreen render works with MUJOCO_GL=backend (probed in a subprocess), and why not."""
    env = dict(os.environ)
    if backend:
        env["MUJOCO_GL"] = backend
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody>"
            "</mujoco>'); r = mujoco.Renderer(m, 16, 16); r.update_scene(mujoco.MjData(m)); r.render(); r.close()")
    try:
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False, f"MUJOCO_GL={backend}: probe timed out"
    if res.returncode == 0:
        return True, ""
    tail = (res.stderr.strip().splitlines() or ["?"])[-1]
    return False, f"MUJOCO_GL={backend or env.get('MUJOCO_GL', '')!r}: {tail}"
