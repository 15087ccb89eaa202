"""slrs: semi-lazy rearrangement planning with SPITE dynamic roadmaps.

The public API, importable from the package root (loaded on first use, so
`import slrs` and `slrs --help` stay fast):

- `load_scene(name_or_path)` -> Scene, `load_workspace(scene)` -> Workspace (robot, checker, grasps, roadmap)
- `Spite.build(ws)`: the dynamic roadmap; `VALID`, `UNKNOWN`, `INVALID` labels
- `Solver(ws, problem, "lrs")` / `Solver(ws, problem, "slrs", spite=Spite.build(ws))`: the search as an
  event stream (`events()`, `run()`, `stats()`)
- `random_problem`, `problem_from_names`, `problem_from_scene`; `save_plan`, `load_plan`, `check_plan`
- `SlrsError`: the base class of every input error
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "load_scene": "slrs.model.scene",
    "scene_from_bytes": "slrs.model.scene_text",
    "bundled_scene_names": "slrs.model.scene_text",
    "plan_to_dict": "slrs.rearrange.plan_file",
    "Scene": "slrs.model.scene",
    "load_workspace": "slrs.roadmap.workspace",
    "Workspace": "slrs.roadmap.workspace",
    "Spite": "slrs.spite.labels",
    "VALID": "slrs.spite.labels",
    "UNKNOWN": "slrs.spite.labels",
    "INVALID": "slrs.spite.labels",
    "Solver": "slrs.rearrange.solver",
    "random_problem": "slrs.rearrange.problem",
    "problem_from_names": "slrs.rearrange.problem",
    "problem_from_scene": "slrs.rearrange.problem",
    "save_plan": "slrs.rearrange.plan_file",
    "load_plan": "slrs.rearrange.plan_file",
    "check_plan": "slrs.rearrange.plan_file",
    "SlrsError": "slrs.core.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'slrs' has no attribute {name!r}")
