"""User MJCF files (scenes, obstacle files): must be MJCF and may read files only inside their own folder.

MuJoCo follows `<include file=...>`, `<mesh file=...>`, `<texture file=...>`, `<hfield file=...>`, ... anywhere on
the disk; `check_file` refuses absolute paths and paths that leave the file's folder (`..`, symlinks) unless
outside paths are allowed: the CLI's `--allow-outside-includes`, or a path wrapped with `allow_outside`.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

from panodp_mjx.errors import SceneError

# <compiler> attributes naming folders that file= attributes are resolved against.
_DIR_ATTRS = ("assetdir", "meshdir", "texturedir")
# Attributes that hold names, not numbers (a geom may be called "inf").
_NAME_ATTRS = frozenset({"name", "class", "childclass", "material", "texture", "mesh", "hfield", "joint", "body",
                         "site", "tendon", "actuator", "target", "objname", "prefix", "model", "key", "plugin",
                         "instance", "skin", "geom", "camera", "light"})


def _non_finite(value: str) -> bool:
    """Whether a numeric attribute value (numbers separated by spaces) holds NaN or +-inf."""
    tokens = value.split()
    try:
        numbers = [float(t) for t in tokens]
    except ValueError:
        return False
    return any(not math.isfinite(x) for x in numbers)


class AllowOutside(str):
    """A path whose MJCF file may read files outside its folder (an explicit user choice)."""


def allow_outside(path: str | os.PathLike | None, allowed: bool = True):
    """`path` marked AllowOutside when `allowed` (None stays None)."""
    return AllowOutside(os.fspath(path)) if allowed and path is not None else path


def _parse(path: str, what: str) -> ET.Element:
    if not os.path.isfile(path):
        raise SceneError(f"{path}: cannot read {what} file (no such file)")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise SceneError(f"{path}: cannot read {what} file ({e.strerror})") from None
    expected = "expected an MJCF model (<mujoco> ... </mujoco>)"
    if not raw.strip():
        raise SceneError(f"{path}: empty file; {expected}")
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as e:
        raise SceneError(f"{path}: invalid MJCF: not XML ({e}); {expected}") from None
    if root.tag != "mujoco":
        kind = {"robot": " (a URDF robot)", "html": " (an HTML page)", "sdf": " (an SDF world)"}.get(root.tag.lower(), "")
        raise SceneError(f"{path}: root element <{root.tag}>{kind}; {expected}")
    return root


def _inside(folder: str, target: str) -> bool:
    folder, target = os.path.realpath(folder), os.path.realpath(target)
    return os.path.commonpath([folder, target]) == folder


def check_file(path: str | os.PathLike, what: str = "scene", allow_outside_paths: bool | None = None,
               _root: str | None = None, _seen: frozenset = frozenset()) -> None:
    """Refuses a file that is not MJCF, or whose include / file= / compiler dir attributes leave its folder.

    Args:
      path: the MJCF file (an AllowOutside path allows outside paths).
      what: what the file is, for messages ('scene', 'obstacle').
      allow_outside_paths: allow absolute and outside paths (default: whether `path` is AllowOutside).
    Raises:
      SceneError: not a file, empty, not XML, another root than <mujoco> (URDF, HTML, ...), a NaN / inf number, or
        a path attribute outside the file's folder (naming the element, attribute and value).
    """
    if allow_outside_paths is None:
        allow_outside_paths = isinstance(path, AllowOutside)
    path = os.fspath(path)
    root_el = _parse(path, what)
    folder = _root or os.path.dirname(os.path.abspath(path))
    seen = _seen | {os.path.realpath(path)}
    for el in root_el.iter():
        for attr, value in el.attrib.items():
            if attr not in _NAME_ATTRS and _non_finite(value):
                label = f" name='{el.get('name')}'" if el.get("name") else ""
                raise SceneError(f"{path}: <{el.tag}{label} {attr}=\"{value}\">: numbers must be finite (NaN / inf "
                                 "refused)")
            if not (attr.startswith("file") or (el.tag == "compiler" and attr in _DIR_ATTRS)):
                continue
            target = value if os.path.isabs(value) else os.path.join(folder, value)
            if not allow_outside_paths and (os.path.isabs(value) or not _inside(folder, target)):
                raise SceneError(
                    f"{path}: <{el.tag} {attr}=\"{value}\"> points outside the {what} file's folder ({folder}); "
                    "paths must be relative and stay inside it (pass --allow-outside-includes to allow this)")
            if el.tag == "include" and attr == "file" and os.path.realpath(target) not in seen:
                check_file(target, what, allow_outside_paths, _root=folder, _seen=seen)
