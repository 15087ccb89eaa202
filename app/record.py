"""`slrs record [SCENE] --seed N --out run.html`: one self-contained HTML file of a solved run that opens in a
browser without the server: the search timeline (every solver event a step, with its sentence as a caption
above the shelf, the tree, the arrangement, SPITE's labels and the arm following) and then the plan's replay.
`slrs record --lesson NAME --out lesson.html` records a lesson instead: each stop in turn, with its caption.

It uses what viser 1.1.1 offers for this rather than a player of our own: the server's scene serializer
(`get_scene_serializer`, which records every scene message with timestamps) and its `as_html`, which bundles the
recording into viser's own client page with its playback bar (play, pause, scrub). The workbench runs on a
server no browser connects to; every change it makes to the scene goes into the recording.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slrs import ALGORITHMS

if TYPE_CHECKING:
    from slrs import Problem, Workspace

STEP_S = 0.8  # seconds each search step shows in the recording
REPLAY_FPS = 15.0  # plan replay frames per second of the recording (the plan's frames are subsampled to it)
REPLAY_STRIDE = 3  # every how many plan frames one is recorded
STOP_S = 6.0  # seconds each lesson stop shows in the recording
MAX_BYTES = 20_000_000  # bytes: what a recording of the default problem may weigh at most, to open quickly offline


@dataclass
class Recording:
    path: Path
    bytes: int
    steps: int
    frames: int
    solved: bool
    seconds: float  # the recording's duration


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `record` to the `slrs` CLI (through slrs_app.main.register, the `slrs.commands` entry point)."""
    p = subparsers.add_parser("record", help="record a solved run (search timeline and plan replay) as one HTML file")
    p.add_argument("scene", nargs="?", default=None, help="scene file or bundled scene name (default shelf_3x6)")
    p.add_argument("--seed", type=int, default=None,
                   help="draw a random problem with this seed (as `slrs plan --seed`; also the solver's seed)")
    p.add_argument("--objects", type=int, default=None, help="number of objects for a random problem")
    p.add_argument("--algorithm", choices=ALGORITHMS, default="slrs")
    p.add_argument("--budget", type=float, default=60.0, help="time budget in seconds")
    p.add_argument("--out", default="run.html", help="the HTML file to write (default run.html)")
    p.add_argument("--lesson", default=None, metavar="NAME",
                   help="record this lesson's stops with their captions instead (a shipped lesson or a lesson file; "
                        "SCENE, --seed, --objects, --algorithm and --budget then come from the lesson)")
    p.set_defaults(func=cmd_record)


def problem_for(ws: Workspace, seed: int | None, objects: int | None) -> Problem:
    """The scene's problem, or a random one of `objects` objects (default: the scene's count) drawn from `seed`."""
    from slrs import problem_from_scene, random_problem

    if seed is None:
        return problem_from_scene(ws)
    n = objects if objects is not None else len(ws.scene.object_names) or 3
    return random_problem(ws, n, seed)


def caption_position(ws: Workspace) -> np.ndarray:
    """Where the caption stands: above the shelf's far top-left corner (it is drawn on top, at screen size)."""
    from slrs_app.views.camera import shelf_bounds

    lo, hi = shelf_bounds(ws)
    return np.array([hi[0], hi[1], hi[2] + 0.12])


def _out_path(out: str | Path) -> Path:
    from slrs import SlrsError

    path = Path(out)
    if path.is_dir():
        raise SlrsError(f"--out: {path} is a folder; give a file name such as run.html")
    if not path.parent.exists():
        raise SlrsError(f"--out: folder {path.parent} does not exist")
    return path


def record_lesson(name: str, out: str | Path) -> Recording:
    """Walk a lesson's stops on a headless workbench, recording its scene with each stop's caption above the shelf
    for STOP_S seconds, and write the HTML file (the offline player's bar steps through the stops)."""
    import viser
    from slrs_app.model.lessons import load_lesson
    from slrs_app.panels.lessons import open_lesson, show_stop
    from slrs_app.workbench import Workbench

    from slrs import Spite, load_workspace

    path = _out_path(out)
    lesson = load_lesson(name)
    ws = load_workspace(lesson.spec.scene)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = Workbench(server, ws, Spite.build(ws), lesson_captions=True)
        for view in (bench.tree_view, *bench.compare_views.values()):
            view.batched = False  # the offline player draws plain meshes only (see TreeView)
        tab = bench.lessons_tab
        open_lesson(bench, tab, lesson.name)
        player = tab.player
        assert player is not None
        rec = server.get_scene_serializer()
        rec.insert_sleep(STOP_S)
        for k in range(1, len(player)):
            player.go(k)
            show_stop(bench, tab)
            rec.insert_sleep(STOP_S)
        html = rec.as_html()
        stops = len(player)
    finally:
        server.stop()
    path.write_text(html, encoding="utf-8")
    return Recording(path, path.stat().st_size, stops, 0, True, STOP_S * stops)


def record(scene: str | None, out: str | Path, seed: int | None = None, objects: int | None = None,
           algorithm: str = "slrs", budget_s: float = 60.0) -> Recording:
    """Solve the problem step by step on a headless workbench, recording its scene, and write the HTML file."""
    import viser
    from slrs_app.workbench import Workbench

    from slrs import Solved, Spite, load_workspace

    path = _out_path(out)
    ws = load_workspace(scene)
    problem = problem_for(ws, seed, objects)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = Workbench(server, ws, Spite.build(ws))
        bench.tree_view.batched = False  # the offline player draws plain meshes only (see TreeView)
        bench.editor.set_problem(problem.names, problem.start, problem.goal, problem.shapes)
        s = bench.session
        s.algorithm, s.seed, s.budget_s = algorithm, seed or 0, float(budget_s)
        # The tab's settings are what a step reads (viser 1.1.1: mypy misses the setters).
        bench.solver_tab.algorithm.value = algorithm  # type: ignore[misc]
        bench.solver_tab.solver_seed.value = seed or 0  # type: ignore[misc]
        bench.solver_tab.budget.value = float(budget_s)  # type: ignore[misc]
        where = caption_position(ws)
        caption = server.scene.add_label("/caption", f"{algorithm.upper()} on {problem.describe()}",
                                         position=tuple(where), font_screen_scale=1.1, anchor="bottom-left")
        rec = server.get_scene_serializer()
        rec.insert_sleep(STEP_S)
        duration = STEP_S
        while not s.finished:
            s.step()
            tl = s.timeline
            if tl is None or len(tl) == 0:
                break
            step = tl.steps[-1]
            caption.text = f"step {step.index + 1}: {step.sentence}"
            rec.insert_sleep(STEP_S)
            duration += STEP_S
        steps = 0 if s.timeline is None else len(s.timeline)
        frames = 0
        solved = isinstance(s.result, Solved)
        frames_tl = bench.replay.timeline
        if solved and frames_tl is not None:
            n_actions = int(frames_tl.action.max()) + 1
            for k in list(range(0, len(frames_tl), REPLAY_STRIDE)) + [len(frames_tl) - 1]:
                bench.replay.show(k)
                caption.text = f"plan replay: action {int(frames_tl.action[k]) + 1} of {n_actions}"
                rec.insert_sleep(1.0 / REPLAY_FPS)
                duration += 1.0 / REPLAY_FPS
                frames += 1
        elif s.result is not None:
            caption.text = f"no plan: {getattr(s.result, 'reason', '')}"
            rec.insert_sleep(STEP_S)
        html = rec.as_html()
    finally:
        server.stop()
    path.write_text(html, encoding="utf-8")
    return Recording(path, path.stat().st_size, steps, frames, solved, duration)


def cmd_record(args: argparse.Namespace) -> int:
    from slrs import require

    require("app", "slrs record")
    if args.lesson is not None:
        r = record_lesson(args.lesson, args.out)
        print(f"{r.path}: {r.bytes / 1e6:.1f} MB, {r.steps} lesson stops ({r.seconds:.0f} s); "
              f"opens in a browser without the server")
        return 0
    r = record(args.scene, args.out, args.seed, args.objects, args.algorithm, args.budget)
    state = "solved" if r.solved else "not solved"
    print(f"{r.path}: {r.bytes / 1e6:.1f} MB, {r.steps} search steps and {r.frames} replay frames "
          f"({r.seconds:.0f} s), {state}; opens in a browser without the server")
    return 0 if r.solved else 1
