"""Files the workbench exchanges with the browser: bundled scene names, plan downloads.

The page never names a server path: scenes come from the bundled set or an upload, and scenes and plans
leave as browser downloads (viser's send_file_download). Nothing here writes to the server's disk.
"""

from __future__ import annotations

import json

from slrs import (
    Plan,
    Scene,
    SlrsError,
    Stats,
    Workspace,
    bundled_scene_names,
    load_scene,
    plan_to_dict,
)


def initial_bundled(current: str) -> str:
    """The dropdown's first value: the loaded scene when it is a bundled one, else the first bundled scene."""
    names = bundled_scene_names()
    return current if current in names else names[0]


def bundled_scene(name: str) -> Scene:
    """A bundled scene by name; any other value (a path, say) is refused, not looked up on disk."""
    if name not in bundled_scene_names():
        raise SlrsError(f"Bundled scene: {name[:80]!r} is not a bundled scene")
    return load_scene(name)


def plan_download(ws: Workspace, plan: Plan, stats: Stats) -> tuple[str, bytes]:
    """(file name, JSON bytes) of the plan file for a browser download."""
    return f"{ws.scene.name}_plan.json", json.dumps(plan_to_dict(ws, plan, stats)).encode()
