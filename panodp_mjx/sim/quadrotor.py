"""Primitive quadrotor visual model (rendering only): hub, four arms, four motors and rotors, a heading marker and
optional camera marks, sized from the collision-proxy radius.

Every geom is in geom group 2 (`world.GROUP_VISUAL`, never sensed by the default depth sensor, never an obstacle
for the metrics), has contype = conaffinity = 0 and zero mass, so adding it to a simulated drone body changes
neither physics nor sensing. Body frame (docs/ARCHITECTURE.md): x forward (the heading), y left, z up (thrust).

* hub: box + canopy; arms: an "X" of two boxes at +-45 deg; motors at the arm tips; rotors: thin translucent discs,
  the two front ones orange, the back ones grey; a red sphere on the nose marks the heading.
* camera marks (``frusta=True``): a small box per camera at body yaw 0 / 90 / 180 / 270 deg (front, left, back,
  right) with a translucent elongated ellipsoid pointing out along the camera axis.
* the hub and arms are the "shell" (`shell_names`): the renderer recolours them by drone state.

Everything fits inside the proxy sphere at scale 1 (the rotor tips reach 0.92 r). `standalone_spec` builds a tiny
model showing one quadrotor on a mocap body (assets/quadrotor.xml is written by ``python -m panodp_mjx.sim.quadrotor``).
"""

from __future__ import annotations

import argparse
import math
from typing import Sequence

import mujoco

GROUP_VISUAL = 2  # = world.GROUP_VISUAL (not imported: world imports this module lazily)
CAMERA_YAWS_DEG = (0.0, 90.0, 180.0, 270.0)
SHELL_RGBA = (0.2, 0.45, 0.9, 1.0)
DARK_RGBA = (0.15, 0.15, 0.17, 1.0)
FRONT_ROTOR_RGBA = (0.98, 0.55, 0.12, 0.6)
BACK_ROTOR_RGBA = (0.85, 0.85, 0.85, 0.45)
NOSE_RGBA = (0.95, 0.1, 0.1, 1.0)
CAMERA_RGBA = (0.1, 0.1, 0.1, 1.0)
FRUSTUM_RGBA = (0.3, 0.9, 1.0, 0.22)
# Dimensions as fractions of the proxy radius r.
HUB_HALF = (0.26, 0.17, 0.07)
CANOPY_HALF = (0.2, 0.12, 0.07)
ARM_HALF = (0.62, 0.035, 0.025)
ARM_REACH = ARM_HALF[0]  # hub centre to motor axis
MOTOR_SIZE = (0.07, 0.05)  # cylinder radius, half height
ROTOR_SIZE = (0.3, 0.008)
ROTOR_Z = 0.085
NOSE_R = 0.07
CAMERA_HALF = (0.035, 0.06, 0.045)
CAMERA_RADIUS = 0.3
FRUSTUM_HALF = (0.24, 0.08, 0.06)

_GEOM = mujoco.mjtGeom


def _yaw_quat(yaw_rad: float) -> list[float]:
    return [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]


def shell_names(body_name: str) -> tuple[str, ...]:
    """Names of the geoms recoloured by state: hub and the two arms."""
    return (f"{body_name}_vis_hub", f"{body_name}_vis_arm0", f"{body_name}_vis_arm1")


def add_visual(body: mujoco.MjsBody, drone_radius: float, *, frusta: bool = False, scale: float = 1.0,
               rgba: Sequence[float] = SHELL_RGBA, name: str | None = None) -> list[str]:
    """Adds the quadrotor visual geoms to `body` (module docstring).

    Args:
      body: the MjSpec body to decorate (its frame is the drone's body frame).
      drone_radius: collision-proxy radius r (m); every dimension is a fraction of r * scale.
      frusta: also add the four camera marks.
      scale: size multiplier (e.g. > 1 to see drones in a wide overhead view).
      rgba: colour of the shell (hub and arms).
      name: prefix of the geom names (default: the body's name).

    Returns:
      The names of the added geoms.
    """
    r = float(drone_radius) * float(scale)
    prefix = name or body.name
    names = []

    def geom(part, gtype, size, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), colour=DARK_RGBA):
        gname = f"{prefix}_vis_{part}"
        body.add_geom(name=gname, type=gtype, size=[*(float(s) * r for s in size), *[0.0] * (3 - len(size))],
                      pos=[float(p) * r for p in pos], quat=list(quat), rgba=list(colour), group=GROUP_VISUAL,
                      contype=0, conaffinity=0, density=0.0)
        names.append(gname)

    geom("hub", _GEOM.mjGEOM_BOX, HUB_HALF, colour=rgba)
    geom("canopy", _GEOM.mjGEOM_ELLIPSOID, CANOPY_HALF, pos=(-0.02, 0.0, HUB_HALF[2]))
    for k, yaw in enumerate((math.pi / 4, -math.pi / 4)):
        geom(f"arm{k}", _GEOM.mjGEOM_BOX, ARM_HALF, quat=_yaw_quat(yaw), colour=rgba)
    c = ARM_REACH / math.sqrt(2.0)
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1))):
        geom(f"motor{k}", _GEOM.mjGEOM_CYLINDER, MOTOR_SIZE, pos=(sx * c, sy * c, 0.03))
        geom(f"rotor{k}", _GEOM.mjGEOM_CYLINDER, ROTOR_SIZE, pos=(sx * c, sy * c, ROTOR_Z),
             colour=FRONT_ROTOR_RGBA if sx > 0 else BACK_ROTOR_RGBA)
    geom("nose", _GEOM.mjGEOM_SPHERE, (NOSE_R,), pos=(HUB_HALF[0] + 0.5 * NOSE_R, 0.0, 0.01), colour=NOSE_RGBA)
    if frusta:
        for k, yaw_deg in enumerate(CAMERA_YAWS_DEG):
            yaw = math.radians(yaw_deg)
            u = (math.cos(yaw), math.sin(yaw))
            geom(f"cam{k}", _GEOM.mjGEOM_BOX, CAMERA_HALF, pos=(CAMERA_RADIUS * u[0], CAMERA_RADIUS * u[1], 0.0),
                 quat=_yaw_quat(yaw), colour=CAMERA_RGBA)
            reach = CAMERA_RADIUS + FRUSTUM_HALF[0]
            geom(f"frustum{k}", _GEOM.mjGEOM_ELLIPSOID, FRUSTUM_HALF, pos=(reach * u[0], reach * u[1], 0.0),
                 quat=_yaw_quat(yaw), colour=FRUSTUM_RGBA)
    return names


def standalone_spec(drone_radius: float = 0.15, frusta: bool = True) -> mujoco.MjSpec:
    """A small model showing one quadrotor on a mocap body `quadrotor`, its proxy sphere (group 1, translucent),
    a floor and a light: the visual model on its own (assets/quadrotor.xml)."""
    spec = mujoco.MjSpec()
    spec.modelname = "quadrotor_visual"
    spec.stat.extent = 4.0 * drone_radius
    spec.stat.center = [0.0, 0.0, 0.5]
    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    wb.add_geom(name="floor", type=_GEOM.mjGEOM_PLANE, size=[2.0, 2.0, 0.1], rgba=[0.85, 0.85, 0.82, 1.0])
    body = wb.add_body(name="quadrotor", pos=[0.0, 0.0, 0.5], mocap=True)
    body.add_geom(name="quadrotor_proxy", type=_GEOM.mjGEOM_SPHERE, size=[drone_radius, 0, 0],
                  rgba=[0.2, 0.45, 0.9, 0.15], group=1, contype=0, conaffinity=0)
    add_visual(body, drone_radius, frusta=frusta)
    return spec


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description="write the standalone quadrotor visual model as MJCF")
    p.add_argument("--out", default="assets/quadrotor.xml")
    p.add_argument("--radius", type=float, default=0.15, help="collision-proxy radius r (m)")
    p.add_argument("--no-frusta", action="store_true", help="leave out the camera marks")
    a = p.parse_args(argv)
    xml = standalone_spec(a.radius, frusta=not a.no_frusta).to_xml()
    header = ("<!-- Quadrotor visual model of panodp_mjx/sim/quadrotor.py (geom group 2, contype = conaffinity = 0,\n"
              "     zero mass), on a mocap body with its collision-proxy sphere (group 1). Regenerate with\n"
              "     `python -m panodp_mjx.sim.quadrotor --out assets/quadrotor.xml`. -->\n")
    with open(a.out, "w") as f:
        f.write(header + xml)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()


__all__ = ["add_visual", "shell_names", "standalone_spec", "CAMERA_YAWS_DEG", "GROUP_VISUAL"]
