"""LRS and sLRS side by side (in the Solver tab's "LRS vs sLRS" folder): one step slider and back / forward /
to-the-divergence buttons drive both recorded runs' trees together; what each run did at the step, where the
two searches first part, and their counters next to each other."""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser
from slrs_app.model.compare import ALGORITHMS, COUNTED, PairedRun
from slrs_app.panels.timeline import KIND_COLORS

from slrs import Algorithm

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

NAMES = {a: Algorithm(a).info.label for a in ALGORITHMS}
BACK, FORWARD, DIVERGENCE = "\u25c0 both back", "both forward \u25b6", "to the divergence"
NO_RUN = "_Compare on this problem: both searches run with the same seed, then step them together here_"


@dataclass
class CompareSection:
    side: viser.GuiCheckboxHandle
    scrub: viser.GuiSliderHandle
    nav: viser.GuiButtonGroupHandle
    steps_html: viser.GuiHtmlHandle
    counters_md: viser.GuiMarkdownHandle
    following: bool = False  # the slider is being moved by the workbench, not by the user


def divergence_text(run: PairedRun) -> str:
    """Where the two searches first part, in words."""
    d = run.divergence
    if d is None:
        return "LRS and sLRS make exactly the same steps on this problem."
    weights = "" if run.weights_differ is None or run.weights_differ >= d else (
        f" (their weights differ from step {run.weights_differ + 1} on: LRS does not weigh actions)")
    return f"The searches part at step {d + 1}{weights}."


def steps_html(run: PairedRun | None, k: int) -> str:
    """Shared step k: what each run did, and where they part (ringed in magenta in both trees)."""
    if run is None:
        return ""
    d = run.divergence
    rows = [f"<div>step {k + 1} of {len(run)} &middot; {html.escape(divergence_text(run))}</div>"]
    for alg in ALGORITHMS:
        tl = run.timelines[alg]
        j = run.step_index(alg, k)
        s = tl.steps[j]
        tag = f'<b style="color:{KIND_COLORS.get(str(s.kind), "#555555")}">{html.escape(str(s.kind))}</b>'
        done = "" if j == k else f" <i>(its run ended at step {j + 1})</i>"
        parted = ' <b style="color:#e600a0">&#9679; parts here</b>' if d is not None and j == d == k else ""
        rows.append(f'<div style="margin-top:0.35em"><b>{NAMES[alg]}</b>{done}{parted}: {tag}: '
                    f"{html.escape(s.sentence)}</div>")
    return '<div style="font-size:0.85em;line-height:1.35;padding:0 0.5em">' + "".join(rows) + "</div>"


def counters_markdown(run: PairedRun | None, k: int) -> str:
    """The two runs' counters at shared step k, next to each other, then their final statistics."""
    if run is None:
        return NO_RUN
    c = run.counters(k)
    head = f"| at step {k + 1} | LRS | sLRS |\n|---|---|---|\n"
    rows: list[tuple[str, object, object]] = [(str(kind), c["lrs"][str(kind)], c["slrs"][str(kind)])
                                              for kind in COUNTED]
    rows.append(("tree nodes", c["lrs"]["tree nodes"], c["slrs"]["tree nodes"]))
    s = run.stats
    solved = ["yes" if s[a].solved else "no" for a in ALGORITHMS]
    rows += [("**final:** solved", solved[0], solved[1]),
             ("candidate plans", s["lrs"].candidates, s["slrs"].candidates),
             ("edge checks", s["lrs"].motion_validations, s["slrs"].motion_validations),
             ("steps", len(run.timelines["lrs"]), len(run.timelines["slrs"])),
             ("time (s)", f"{s['lrs'].total_s:.2f}", f"{s['slrs'].total_s:.2f}")]
    return head + "\n".join(f"| {a} | {b} | {c_} |" for a, b, c_ in rows)


def build_compare_section(gui: viser.GuiApi, bench: Workbench) -> CompareSection:
    """The side-by-side controls (inside the LRS vs sLRS folder), bound to the workbench's paired run."""
    side = gui.add_checkbox("Side by side trees", False, disabled=True,
                            hint="draw the LRS and the sLRS tree in place of the solver's tree")
    scrub = gui.add_slider("Both at step", 1, 2, 1, 1, disabled=True, hint="one slider for both runs")
    nav = gui.add_button_group("Both", (BACK, FORWARD, DIVERGENCE))
    steps = gui.add_html(steps_html(None, 0))
    counters = gui.add_markdown(counters_markdown(None, 0))
    sec = CompareSection(side, scrub, nav, steps, counters)

    @side.on_update
    def _(_: viser.GuiEvent) -> None:
        if not sec.following:
            bench.set_side_by_side(bool(side.value))

    @scrub.on_update
    def _(_: viser.GuiEvent) -> None:
        if not sec.following:
            bench.show_compare(int(scrub.value) - 1)

    @nav.on_click
    def _(_: viser.GuiEvent) -> None:
        run, v = bench.paired, str(nav.value)
        if run is None:
            return
        k = bench.compare_step
        if v == BACK:
            k -= 1
        elif v == FORWARD:
            k += 1
        elif run.divergence is not None:
            k = run.divergence
        bench.show_compare(k)

    return sec


def follow_compare(sec: CompareSection, run: PairedRun | None, k: int, side: bool) -> None:
    """Shared step k of `run` is shown (or no run): slider, checkbox, sentences and counters follow."""
    n = 0 if run is None else len(run)
    sec.following = True
    try:
        sec.side.disabled = run is None
        sec.side.value = side  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setter)
        sec.scrub.max = max(n, 2)
        sec.scrub.value = max(k + 1, 1)  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setter)
        sec.scrub.disabled = n < 2
    finally:
        sec.following = False
    sec.steps_html.content = steps_html(run, k)
    sec.counters_md.content = counters_markdown(run, k)
