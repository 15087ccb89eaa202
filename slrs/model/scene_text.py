"""Scene file contents as bytes: bounded, decoded and parsed into a dict before validation.

Kept apart from `scene.py` (a roadmap-cache key module) so reading rules can tighten without
invalidating every cached roadmap. Used for the workbench's uploads, which have no place on disk.
"""

from __future__ import annotations

import tomllib
from typing import Any

from slrs.model.scene import SCENES_DIR, Scene, SceneError, scene_from_dict

MAX_SCENE_BYTES = 1_000_000
MAX_SCENE_DEPTH = 8


def bundled_scene_names() -> list[str]:
    """Names of the bundled scenes (what `load_scene(name)` accepts besides a path)."""
    return sorted(q.stem for q in SCENES_DIR.glob("*.toml"))


def _depth(value: Any) -> int:
    """Nesting depth of parsed TOML (tables and arrays), iteratively (no recursion limit to hit)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return deepest


def parse_scene_toml(raw: bytes, where: str) -> dict[str, Any]:
    """Scene TOML bytes -> dict; size, encoding, syntax and nesting problems are one-line SceneErrors naming `where`."""
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError(f"{where}: {len(raw)} bytes is too large for a scene file (limit {MAX_SCENE_BYTES})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError(f"{where}: not a UTF-8 text file "
                         f"(byte {e.object[e.start]:#04x} at offset {e.start})") from None
    if "\0" in text:
        raise SceneError(f"{where}: not a text file (it contains NUL bytes)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{where}: not valid TOML ({str(e).splitlines()[0][:200]})") from None
    except RecursionError:
        raise SceneError(f"{where}: nested deeper than a scene file can be (limit {MAX_SCENE_DEPTH})") from None
    if _depth(data) > MAX_SCENE_DEPTH:
        raise SceneError(f"{where}: nested deeper than a scene file can be (limit {MAX_SCENE_DEPTH})")
    return data


def scene_from_bytes(raw: bytes, name: str) -> Scene:
    """A scene from file contents that have no place on disk (the workbench's upload), named `name` in errors.

    Such a scene cannot point at files next to it: its robot must be a `package://` URI, and it can have
    no mesh obstacles from files and no MoveIt planning scene.
    """
    where = name or "<upload>"
    data = parse_scene_toml(raw, where)
    robot = data.get("robot")
    urdf = robot.get("urdf") if isinstance(robot, dict) else None
    if urdf is not None and not (isinstance(urdf, str) and urdf.startswith("package://")):
        raise SceneError(f"{where}: field robot.urdf: an uploaded scene can only name a package:// URDF "
                         f"(value {str(urdf)[:80]!r})")
    files = ["moveit.file"] if data.get("moveit") is not None else []
    obstacles = data.get("obstacles")
    if isinstance(obstacles, list):
        files += [f"obstacles.{i}.file" for i, ob in enumerate(obstacles) if isinstance(ob, dict) and "file" in ob]
    if files:  # it would be read from the server's disk, relative to wherever the server runs
        raise SceneError(f"{where}: field {files[0]}: an uploaded scene cannot name other files (meshes and "
                         "MoveIt scenes load from scene files on disk)")
    try:
        return scene_from_dict(data, None)
    except SceneError as e:
        raise SceneError(str(e).replace("<scene>", where, 1).splitlines()[0]) from None
