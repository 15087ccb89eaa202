"""The Replay tab: play, pause and scrub the solved plan, and export it as a plan file."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser
from slrs_app.model.files import plan_download
from slrs_app.model.replay import Replay
from slrs_app.panels.common import guarded

from slrs import SlrsError, Solved

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

NO_PLAN = "_solve a problem first (Solver tab)_"


@dataclass
class ReplayTab:
    replay_info: viser.GuiMarkdownHandle
    play_btn: viser.GuiButtonHandle
    pause_btn: viser.GuiButtonHandle
    scrub: viser.GuiSliderHandle
    speed: viser.GuiSliderHandle
    export_btn: viser.GuiButtonHandle
    timed: viser.GuiCheckboxHandle | None = None
    real_speed: viser.GuiSliderHandle | None = None
    show_raw: viser.GuiCheckboxHandle | None = None
    following: bool = False  # the slider is being moved by playback, not by the user


def build_replay_tab(gui: viser.GuiApi, bench: Workbench) -> ReplayTab:
    """The Replay tab's controls, bound to the workbench's replay (the plan comes from the solver session)."""
    r, g = bench.replay, guarded(bench.notify)
    replay_info = gui.add_markdown(NO_PLAN)
    play_btn = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, disabled=True)
    pause_btn = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, disabled=True)
    scrub = gui.add_slider("Frame", 0, 1, 1, 0, disabled=True)
    speed = gui.add_slider("Frames per second", 5, 120, 5, 30)
    timed = gui.add_checkbox("Timed trajectory", r.timed,
                             hint="play the plan as the arm runs it, timed within its velocity and acceleration "
                                  "limits (off: one frame per waypoint)")
    real_speed = gui.add_slider("Speed (x real time)", 0.25, 8.0, 0.25, r.speed)
    show_raw = gui.add_checkbox("Show raw path", False,
                                hint="draw the tool's path along the roadmap's raw motions (red) beside the "
                                     "post-processed ones the plan runs (green)")
    with gui.add_folder("Export"):
        export_btn = gui.add_button("Export plan", icon=viser.Icon.DOWNLOAD, disabled=True)
    tab = ReplayTab(replay_info, play_btn, pause_btn, scrub, speed, export_btn, timed, real_speed, show_raw)

    @play_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        r.fps = float(speed.value)
        r.play()

    @pause_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        r.pause()

    @speed.on_update
    def _(_: viser.GuiEvent) -> None:
        r.fps = float(speed.value)

    @real_speed.on_update
    def _(_: viser.GuiEvent) -> None:
        r.speed = float(real_speed.value)

    @timed.on_update
    @g
    def _(_: viser.GuiEvent) -> None:
        r.timed = bool(timed.value)
        r.load(r.plan)
        refresh_replay_tab(tab, r, True)

    @show_raw.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.show_plan_paths(bool(show_raw.value))

    @scrub.on_update
    def _(_: viser.GuiEvent) -> None:
        if not tab.following:
            r.pause()
            r.show(int(scrub.value))

    @export_btn.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        res = bench.session.result
        if not isinstance(res, Solved):
            raise SlrsError("no solved plan to export")
        name, content = plan_download(bench.editor.ws, res.plan, res.stats)
        bench.notify("Plan exported", f"{name} sent to your browser's downloads", event.client)
        if event.client is not None:
            event.client.send_file_download(name, content)

    return tab


def follow_frame(tab: ReplayTab, k: int) -> None:
    """Playback showed frame k: move the slider along without it seeking."""
    tab.following = True
    try:
        tab.scrub.value = k  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setter)
    finally:
        tab.following = False


def refresh_replay_tab(tab: ReplayTab, replay: Replay, new_plan: bool) -> None:
    """Enable the controls while there is a plan to replay; `new_plan`: one was just loaded (its frame count and
    description go up)."""
    plan, tl = replay.plan, replay.timeline
    if new_plan and plan is not None and tl is not None:
        tab.scrub.max = max(len(tl) - 1, 1)
        timing = f", runs in {tl.t[-1]:.2f} s within the joint limits" if tl.t is not None and len(tl.t) else ""
        tab.replay_info.content = (f"plan: {len(plan.actions)} actions, {len(tl)} frames{timing}  \n"
                                   f"{plan.problem.describe()}")
    if plan is None:
        tab.replay_info.content = NO_PLAN
    for h in (tab.play_btn, tab.pause_btn, tab.scrub, tab.export_btn):
        h.disabled = plan is None
