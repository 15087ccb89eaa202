"""Benchmark rows as an OMPL benchmark log, so OMPL's tools can read rearrangement results.

The format is the plain-text one OMPL documents ("The benchmark logfile format", an EBNF in
OMPL's benchmarking docs); `ompl_benchmark_statistics.py LOG -d results.db` turns it into the
SQLite database Planner Arena (plannerarena.org) reads. One log is one experiment (a scene
and an object count); each planner setting ("lrs", "slrs+spite", ...) is one of its planners,
and every trial one run, with OMPL's `time` and `solved` and the rearrangement counters
(prunes, perturbations, exact edge checks, actions validated, plan length and its bounds)
as run properties.
"""

from __future__ import annotations

import datetime
import platform
import socket
from pathlib import Path

from slrs.core.errors import SlrsError
from slrs.core.version import VERSION

# (row key, OMPL run property name, type). Property names may hold spaces; the type is the last word.
RUN_PROPERTIES = [
    ("total_s", "time", "REAL"),
    ("solved", "solved", "BOOLEAN"),
    ("plan_length", "plan length", "INTEGER"),
    ("objects_to_move", "objects to move", "INTEGER"),
    ("lower_bound", "lower bound", "INTEGER"),
    ("buffer_moves", "buffer moves", "INTEGER"),
    ("reachability_prunes", "reachability prunes", "INTEGER"),
    ("motion_prunes", "motion prunes", "INTEGER"),
    ("perturbations", "perturbations", "INTEGER"),
    ("motion_validations", "exact edge checks", "INTEGER"),
    ("action_validations", "actions motion validated", "INTEGER"),
    ("roadmap_queries", "roadmap queries", "INTEGER"),
    ("expansions", "expansions", "INTEGER"),
    ("candidates", "candidate plans", "INTEGER"),
    ("search_s", "search time", "REAL"),
    ("motion_s", "motion validation time", "REAL"),
]


def _value(row: dict, key: str, kind: str) -> str:
    v = row.get(key)
    if v is None or v == "":
        return ""
    if kind == "BOOLEAN":
        return "1" if v in (True, 1, "1", "True", "true") else "0"
    if kind == "INTEGER":
        return str(int(float(v)))
    return repr(float(v))


def log_text(experiment: str, rows: list[dict], seed: int = 0, time_limit: float = 0.0, total_s: float = 0.0,
             setup: dict | None = None) -> str:
    """The log of one experiment; planners in the order they first appear in `rows`."""
    planners = list(dict.fromkeys(r.get("planner", r["algorithm"]) for r in rows))
    runs = {p: [r for r in rows if r.get("planner", r["algorithm"]) == p] for p in planners}
    counts = {len(v) for v in runs.values()}
    name = experiment.replace(" ", "_")
    lines = [f"slrs version {VERSION}", f"Experiment {name}",
             f"Running on {socket.gethostname() or 'localhost'}",
             f"Starting at {datetime.datetime.now().strftime('%Y-%m-%d %H:%M:%S')}", "<<<|"]
    lines += [f"{k} = {v}" for k, v in (setup or {}).items()] or ["slrs rearrangement benchmark"]
    lines += ["|>>>", "<<<|", platform.processor() or platform.machine() or "unknown cpu", "|>>>",
              f"{int(seed)} is the random seed", f"{float(time_limit)} seconds per run", "0.0 MB per run"]
    if len(counts) == 1:
        lines.append(f"{counts.pop()} runs per planner")
    lines += [f"{float(total_s)} seconds spent to collect the data", "0 enum types", f"{len(planners)} planners"]
    for p in planners:
        mine = runs[p]
        first = mine[0]
        common = {"algorithm": first["algorithm"], "strategy": first.get("strategy", "random"),
                  "reachability": first.get("reachability", "approach")}
        lines += [p.replace(" ", "_"), f"{len(common)} common properties"]
        lines += [f"{k} = {v}" for k, v in common.items()]
        lines.append(f"{len(RUN_PROPERTIES)} properties for each run")
        lines += [f"{label} {kind}" for _, label, kind in RUN_PROPERTIES]
        lines.append(f"{len(mine)} runs")
        lines += ["".join(f"{_value(r, key, kind)}; " for key, _, kind in RUN_PROPERTIES) for r in mine]
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_log(path: Path, experiment: str, rows: list[dict], **kw) -> Path:
    """Write `log_text(...)` to path (folders created)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(log_text(experiment, rows, **kw))
    except OSError as e:
        raise SlrsError(f"{path}: cannot write the OMPL log ({e.strerror})") from None
    return path
