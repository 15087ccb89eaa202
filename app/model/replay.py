"""A solved plan as a timeline of frames: robot configuration and every object's pose.

The plan's motions carry dense joint paths and which object is held; objects
not held stand on their placements (each its shape standing there), a held one
rides on the tool as its pick grasp holds it. Frames are precomputed once, so scrubbing is a
lookup. `Replay` plays them through a drawing function it is given (the
workbench's), so it knows nothing of viser.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from slrs_app.model.editor import Editor

from slrs import Plan, Workspace

ShowFrame = Callable[[np.ndarray, dict[str, np.ndarray]], None]  # (robot configuration, object poses by name)


@dataclass
class Timeline:
    """Frame k: robot at `q[k]`, object j at `poses[k, j]` (4x4); `held[k]` is the carried object's index or -1."""

    names: list[str]
    q: np.ndarray  # (F, dof)
    poses: np.ndarray  # (F, n, 4, 4)
    held: np.ndarray  # (F,)
    action: np.ndarray  # (F,) index of the plan action each frame belongs to

    def __len__(self) -> int:
        return len(self.q)

    @property
    def centres(self) -> np.ndarray:
        """(F, n, 3): every object's centre in every frame."""
        return self.poses[:, :, :3, 3]


def plan_timeline(ws: Workspace, plan: Plan) -> Timeline:
    """Frames of every motion of every action, in order."""
    problem, scene = plan.problem, ws.scene
    names = list(problem.names)

    def standing(arr: list[int]) -> np.ndarray:
        return np.stack([scene.object_pose(p, s) for p, s in zip(arr, problem.shapes)])

    arr = list(problem.start)
    qs, poses, held, action = [], [], [], []
    for k, act in enumerate(plan.actions):
        for motion in act.motions:
            path = np.asarray(motion.path, dtype=float)
            c = np.repeat(standing(arr)[None], len(path), axis=0)
            h = -1 if motion.held is None else names.index(motion.held)
            if h >= 0:
                c[:, h] = ws.robot.tool_pose(path) @ ws.held_of(act.pick_grasp).tool_T_object
            qs.append(path)
            poses.append(c)
            held.append(np.full(len(path), h))
            action.append(np.full(len(path), k))
            if h >= 0:
                arr[h] = act.to_p  # put down at the end of the carrying motion, before the retreat
        arr[act.obj] = act.to_p
    if not qs:
        home = ws.home[None]
        return Timeline(names, home, standing(arr)[None], np.array([-1]), np.array([0]))
    return Timeline(names, np.vstack(qs), np.concatenate(poses), np.concatenate(held), np.concatenate(action))


class Replay:
    """Plays a plan's timeline through `show_frame`: `show(k)` for scrubbing, `play`/`pause`."""

    def __init__(self, editor: Editor, show_frame: ShowFrame, fps: float = 30.0) -> None:
        self.editor = editor
        self.show_frame = show_frame
        self.fps = fps
        self.timeline: Timeline | None = None
        self.plan: Plan | None = None
        self.frame = 0
        self.on_frame: list[Callable[[int], None]] = []  # the panel's slider follows playback
        self._playing = threading.Event()
        self._generation = 0
        self._lock = threading.Lock()

    @property
    def fps(self) -> float:
        return self._fps

    @fps.setter
    def fps(self, value: float) -> None:
        """Frames per second, kept in 1..240 (a speed of 0 or NaN from the panel used to kill the replay thread)."""
        v = float(value)
        self._fps = min(max(v, 1.0), 240.0) if math.isfinite(v) or v > 0 else 30.0

    @property
    def playing(self) -> bool:
        return self._playing.is_set()

    def load(self, plan: Plan | None) -> None:
        """Use `plan` (None clears), shown at its first frame."""
        self.pause()
        self.plan = plan
        self.timeline = None if plan is None else plan_timeline(self.editor.ws, plan)
        self.frame = 0
        if self.timeline is not None:
            self.show(0)

    def show(self, k: int) -> None:
        """Pose the robot and objects at frame k (clamped)."""
        tl = self.timeline
        if tl is None:
            return
        with self._lock:
            self.frame = k = int(np.clip(k, 0, len(tl) - 1))
            self.show_frame(tl.q[k], dict(zip(tl.names, tl.poses[k])))
        for fn in self.on_frame:
            fn(k)

    def play(self) -> None:
        if self.timeline is None or self.playing:
            return
        if self.frame >= len(self.timeline) - 1:
            self.frame = 0
        self._playing.set()
        self._generation += 1
        gen = self._generation

        def loop() -> None:
            while self._playing.is_set() and gen == self._generation and self.timeline is not None:
                t0 = time.monotonic()
                if self.frame >= len(self.timeline) - 1:
                    break
                self.show(self.frame + 1)
                time.sleep(max(0.0, 1.0 / self.fps - (time.monotonic() - t0)))
            if gen == self._generation:
                self._playing.clear()

        threading.Thread(target=loop, name="slrs-replay", daemon=True).start()

    def pause(self) -> None:
        self._playing.clear()
        self._generation += 1
