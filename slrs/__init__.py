"""slrs: semi-lazy rearrangement planning with SPITE dynamic roadmaps.

The public API, importable from the package root (loaded on first use, so
`import slrs` and `slrs --help` stay fast). The workbench (`slrs_app`) uses
these names only:

- `load_scene(name_or_path)` -> Scene, `load_workspace(scene)` -> Workspace (robot, checker, grasps, roadmap)
- `Spite.build(ws)`: the dynamic roadmap; `VALID`, `UNKNOWN`, `INVALID` labels
- `Solver(ws, problem, "lrs")` / `Solver(ws, problem, "slrs", spite=Spite.build(ws))`: the search as an
  event stream (`events()`, `run()`, `stats()`; the event types, `Stats`, `TreeNode` and the tree-node
  statuses `OPEN` ... `PERTURBATION`); `transfer_estimate`: the transfer path sLRS's weighting uses
- the registry of algorithms and strategies: `Algorithm`, `Strategy` (each member's `info`: an `AlgorithmInfo`
  or `StrategyInfo`), `ALGORITHMS`, `STRATEGIES`, `needs_spite(algorithm, strategy)`, `strategy_help()`
- `Problem`, `random_problem`, `problem_from_names`, `problem_from_scene`; `save_plan`, `load_plan`, `check_plan`
- drawing helpers: `interpolate_many` (edge intermediates), `matrix_to_wxyz`, `resolve_uri` (URDF mesh paths),
  `aabb_overlap`; shapes: `Shape`, `Placed` (a shape at a pose), `overlap_depth`, `yaw_matrix`;
  scene files: `SceneSpec`, `scene_to_toml`; progress: `ProgressFn`, `no_progress`, `TqdmProgress`
- `SlrsError`: the base class of every input error; `require(extra, feature)`: a one-line error naming the pip
  extra to install; `cli_main(argv)`: the `slrs` command
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

# name -> "module" (the same name there) or "module:attribute".
_EXPORTS = {
    "SlrsError": "slrs.core.errors",
    "ProgressFn": "slrs.core.progress",
    "no_progress": "slrs.core.progress",
    "TqdmProgress": "slrs.core.progress",
    "require": "slrs.core.extras",
    "aabb_overlap": "slrs.geometry.obb",
    "obb_world": "slrs.geometry.obb",
    "Placed": "slrs.geometry.shapes",
    "Shape": "slrs.geometry.shapes",
    "overlap_depth": "slrs.geometry.shapes",
    "yaw_matrix": "slrs.geometry.shapes",
    "matrix_to_wxyz": "slrs.geometry.transforms",
    "resolve_uri": "slrs.model.robot",
    "load_scene": "slrs.model.scene",
    "scene_from_bytes": "slrs.model.scene_text",
    "bundled_scene_names": "slrs.model.scene_text",
    "plan_to_dict": "slrs.rearrange.plan_file",
    "Scene": "slrs.model.scene",
    "SceneSpec": "slrs.model.scene",
    "scene_to_toml": "slrs.model.scene",
    "interpolate_many": "slrs.validity.interpolation",
    "load_workspace": "slrs.roadmap.workspace",
    "Workspace": "slrs.roadmap.workspace",
    "Spite": "slrs.spite.labels",
    "VALID": "slrs.spite.labels",
    "UNKNOWN": "slrs.spite.labels",
    "INVALID": "slrs.spite.labels",
    "EdgeSweep": "slrs.spite.sweeps",
    "edge_sweep": "slrs.spite.sweeps",
    "blocked_edges": "slrs.spite.sweeps",
    "Problem": "slrs.rearrange.problem",
    "random_problem": "slrs.rearrange.problem",
    "problem_from_names": "slrs.rearrange.problem",
    "problem_from_scene": "slrs.rearrange.problem",
    "Solver": "slrs.rearrange.solver",
    "transfer_estimate": "slrs.rearrange.weighting",
    "OPEN": "slrs.rearrange.solver",
    "EXPANDED": "slrs.rearrange.solver",
    "REACH_PRUNED": "slrs.rearrange.solver",
    "MOTION_PRUNED": "slrs.rearrange.solver",
    "SPITE_PRUNED": "slrs.rearrange.solver",
    "CANDIDATE": "slrs.rearrange.solver",
    "VALIDATED": "slrs.rearrange.solver",
    "PERTURBATION": "slrs.rearrange.solver",
    "Event": "slrs.rearrange.events",
    "Algorithm": "slrs.rearrange.registry",
    "Strategy": "slrs.rearrange.registry",
    "ALGORITHMS": "slrs.rearrange.registry",
    "STRATEGIES": "slrs.rearrange.registry",
    "AlgorithmInfo": "slrs.rearrange.registry",
    "StrategyInfo": "slrs.rearrange.registry",
    "needs_spite": "slrs.rearrange.registry",
    "strategy_help": "slrs.rearrange.registry",
    "REACHABILITY_MODES": "slrs.rearrange.constraints",
    "TreeNode": "slrs.rearrange.events",
    "Stats": "slrs.rearrange.events",
    "Expanded": "slrs.rearrange.events",
    "ReachabilityPruned": "slrs.rearrange.events",
    "Weighted": "slrs.rearrange.events",
    "CandidatePlan": "slrs.rearrange.events",
    "ActionValidated": "slrs.rearrange.events",
    "ActionFailed": "slrs.rearrange.events",
    "Perturbation": "slrs.rearrange.events",
    "Plan": "slrs.rearrange.events",
    "Solved": "slrs.rearrange.events",
    "Failed": "slrs.rearrange.events",
    "save_plan": "slrs.rearrange.plan_file",
    "load_plan": "slrs.rearrange.plan_file",
    "check_plan": "slrs.rearrange.plan_file",
    "cli_main": "slrs.cli:main",
}

__all__ = sorted(_EXPORTS)

def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module, _, attr = _EXPORTS[name].partition(":")
        value = getattr(import_module(module), attr or name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'slrs' has no attribute {name!r}")
