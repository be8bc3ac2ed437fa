# Downloads (here, with pip) the wheels a bare GPU machine (Python 3.12 + JAX CUDA, no MuJoCo / Flax) needs, into
# the ignored .whl/ folder that device-tool calls carry; bench/gpu_setup.sh installs them there. Versions match the
# CPU venv's requirements.lock (mujoco 4.1.0 needs mujoco-core 4.1.0; mujoco-studio is left out: not needed
# headless; jax is the GPU image's own). 16.7 MB (du -b, 2026-12-25).
# rich, markdown-it-py, mdurl, pygments and pyyaml (flax's and the configs' dependencies, ~2.5 MB) are left out: the GPU
# image has them (the device tool's KINDS.md), and with a paper-size checkpoint carried the tree would not fit.
# orbax-checkpoint + tensorstore (22 MB) are needed by training (checkpoints); left out because nothing we run
# imports them and the carry limit is 64 MiB with the tree: uvloop (optional in orbax), pyopengl (rendering runs on
# the local machine, panodp_mjx/studies/render.py --trajectory).
set -e
# mujoco-mjx's wheel carries 6.5 MB of its own test data (mujoco/mjx/test_data/), which nothing here imports: the
# repacked wheel leaves it (and its RECORD lines) out, so the tree plus the carry stays under 64 MiB.
P=""; for n in 17 24 27 28 31 34 35; do P="$P --platform manylinux_2_${n}_x86_64"; done
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp $P \
  --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .whl \
  mujoco==4.1.0 mujoco-core==4.1.0 mujoco-mjx==4.1.0 flax==0.12.8 optax==0.2.9 \
  msgpack treescope etils absl-py nest-asyncio protobuf humanize \
  simplejson aiofiles trimesh glfw tqdm typing-extensions importlib-resources zipp fsspec chex \
  toolz prometheus-client psutil orbax-checkpoint==0.12.13  # tensorstore: the GPU image has it (22 MB, over the carry budget)
python3 - <<'PY'
import glob, os, zipfile
for w in glob.glob(".whl/mujoco_mjx-*.whl"):
    with zipfile.ZipFile(w) as z:
        drop = [n for n in z.namelist() if n.startswith("mujoco/mjx/test_data/")]
        if not drop:
            continue
        with zipfile.ZipFile(w + ".tmp", "w", zipfile.ZIP_DEFLATED) as out:
            for i in z.infolist():
                if i.filename in drop:
                    continue
                data = z.read(i)
                if i.filename.endswith(".dist-info/RECORD"):
                    data = b"".join(l for l in data.splitlines(True) if not l.startswith(b"mujoco/mjx/test_data/"))
                out.writestr(i, data)
    os.replace(w + ".tmp", w)
    print(f"{w}: left out {len(drop)} test-data files")
PY
du -sh .whl
