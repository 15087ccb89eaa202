"""Scene file contents as bytes: bounded, decoded and parsed into a dict before validation.

The reading rules for every scene, from a file (`load_scene`) or from the workbench's uploads, which
have no place on disk (`scene_from_bytes`); slrs.model.scene validates the dict.
"""

from __future__ import annotations

import tomllib
from typing import Any

from slrs.model.scene_spec import SceneError

MAX_SCENE_BYTES = 1_000_000
MAX_SCENE_DEPTH = 8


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
