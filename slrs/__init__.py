"""slrs: semi-lazy rearrangement planning with SPITE dynamic roadmaps.

The public API, importable from the package root (loaded on first use, so
`import slrs` and `slrs --help` stay fast):

- `load_scene(name_or_path)` -> Scene, `load_workspace(scene)` -> Workspace (robot, checker, grasps, roadmap)
- `Spite.build(ws)`: the dynamic roadmap; `VALID`, `UNKNOWN`, `INVALID` labels
- `Solver(ws, problem, algorithm="lrs"|"slrs")`: the search as an event stream
- `random_problem`, `problem_from_names`, `problem_from_scene`; `save_plan`, `load_plan`, `check_plan`
- `SlrsError`: the base class of every input error
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "load_scene": "slrs.scene",
    "Scene": "slrs.scene",
    "load_workspace": "slrs.workspace",
    "Workspace": "slrs.workspace",
    "Spite": "slrs.spite",
    "VALID": "slrs.spite",
    "UNKNOWN": "slrs.spite",
    "INVALID": "slrs.spite",
    "Solver": "slrs.search",
    "random_problem": "slrs.problem",
    "problem_from_names": "slrs.problem",
    "problem_from_scene": "slrs.problem",
    "save_plan": "slrs.plan",
    "load_plan": "slrs.plan",
    "check_plan": "slrs.plan",
    "SlrsError": "slrs.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'slrs' has no attribute {name!r}")
