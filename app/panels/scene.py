"""The Scene tab: choose, add and remove objects, set goals, draw a random problem, load and save scene files."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser
from slrs_app.model.files import bundled_scene, initial_bundled
from slrs_app.panels.common import guarded

from slrs import bundled_scene_names, scene_from_bytes

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

NO_OBJECT = "(none)"
MAX_OBJECTS = 64  # the Objects field's upper end; the editor refuses more than the scene has placements


@dataclass
class SceneTab:
    summary: viser.GuiMarkdownHandle
    object: viser.GuiDropdownHandle
    free: viser.GuiCheckboxHandle
    goal_mode: viser.GuiCheckboxHandle
    detailed: viser.GuiCheckboxHandle
    add_obj: viser.GuiButtonHandle
    remove_obj: viser.GuiButtonHandle
    clear_goal: viser.GuiButtonHandle
    problem_seed: viser.GuiNumberHandle
    problem_objects: viser.GuiNumberHandle
    random: viser.GuiButtonHandle
    bundled: viser.GuiDropdownHandle
    load: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    save: viser.GuiButtonHandle
    new_shape: viser.GuiDropdownHandle  # the shape "Add object" adds (one of the scene's object shapes)
    fast: viser.GuiCheckboxHandle | None = None  # simple lights (frame rate without a GPU)


def build_scene_tab(gui: viser.GuiApi, bench: Workbench) -> SceneTab:
    """The Scene tab's controls, bound to the workbench's editor."""
    e = bench.editor
    summary = gui.add_markdown("")
    obj = gui.add_dropdown("Object", tuple(e.layout.names) or (NO_OBJECT,), initial_value=e.selected or NO_OBJECT)
    free = gui.add_checkbox("Free placement", False, hint="Drop objects anywhere instead of snapping to the grid")
    goal_mode = gui.add_checkbox("Click sets goal", False,
                                 hint="Clicking a placement marker makes it the selected object's goal")
    detailed = gui.add_checkbox("Detailed robot", False,
                                hint="The URDF's visual meshes (slow without a GPU) instead of its collision meshes")
    fast = gui.add_checkbox("Fast rendering", False,
                            hint="simple lights instead of environment lighting and shadows: several times the frame "
                                 "rate without a GPU")
    with gui.add_folder("Objects"):
        new_shape = gui.add_dropdown("New object", shape_options(bench), initial_value=shape_options(bench)[0],
                                     hint="The shape of the object 'Add object' puts on the shelf")
        add_obj = gui.add_button("Add object", icon=viser.Icon.PLUS)
        remove_obj = gui.add_button("Remove selected", icon=viser.Icon.TRASH, color="red")
        clear_goal = gui.add_button("Clear selected goal")
    with gui.add_folder("Random problem"):
        problem_seed = gui.add_number("Seed", 0, step=1)
        problem_objects = gui.add_number("Objects", max(len(e.layout.names), 1), min=1, max=MAX_OBJECTS, step=1,
                                         hint="objects in a random problem (at most the scene's placements)")
        random = gui.add_button("Draw random problem", icon=viser.Icon.DICE)
    with gui.add_folder("File"):
        # No path fields: files come from the user's machine (upload) and go back to it (download), so
        # no page can make the server read or write a path of its choosing.
        bundled = gui.add_dropdown("Bundled scene", bundled_scene_names(),
                                   initial_value=initial_bundled(e.ws.scene.name))
        load = gui.add_button("Load bundled", icon=viser.Icon.FOLDER_OPEN)
        upload = gui.add_upload_button("Upload scene (.toml)", icon=viser.Icon.UPLOAD, mime_type=".toml",
                                       hint="Load a scene file from this computer")
        save = gui.add_button("Save (download)", icon=viser.Icon.DEVICE_FLOPPY,
                              hint="Download the edited scene as a .toml file")
    g = guarded(bench.notify)

    @obj.on_update
    def _(_: viser.GuiEvent) -> None:
        if obj.value in bench.editor.layout.names:
            bench.editor.select(obj.value)

    @free.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.editor.free_placement = free.value

    @goal_mode.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.editor.click_sets_goal = goal_mode.value

    @detailed.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.scene_view.set_detailed_robot(detailed.value)

    @fast.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.scene_view.set_fast_rendering(bool(fast.value))

    @add_obj.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        options = shape_options(bench)
        bench.editor.add_object(options.index(new_shape.value) if new_shape.value in options else 0)

    @remove_obj.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        if bench.editor.selected is not None:
            bench.editor.remove_object(bench.editor.selected)

    @clear_goal.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        if bench.editor.selected is not None:
            bench.editor.set_goal(bench.editor.selected, None)

    @random.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        bench.editor.random_problem(problem_seed.value, problem_objects.value)

    @load.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        bench.load(bundled_scene(bundled.value), event.client)

    @upload.on_upload
    @g
    def _(event: viser.GuiEvent) -> None:
        f = event.target.value
        bench.load(scene_from_bytes(f.content, f.name), event.client)

    @save.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        name, content = bench.editor.scene_file()
        bench.notify("Saved", f"{name} sent to your browser's downloads", event.client)
        if event.client is not None:
            event.client.send_file_download(name, content)

    return SceneTab(summary, obj, free, goal_mode, detailed, add_obj, remove_obj, clear_goal, problem_seed,
                    problem_objects, random, bundled, load, upload, save, new_shape, fast=fast)


def shape_options(bench: Workbench) -> tuple[str, ...]:
    """The scene's object shapes as dropdown entries, in the scene's shape order."""
    sc = bench.editor.ws.scene
    return tuple(f"{n}: {s.describe()}" for n, s in zip(sc.shape_names, sc.shapes))


def refresh_scene_tab(tab: SceneTab, bench: Workbench) -> None:
    """The object list, the selection and the summary line follow the edited problem."""
    e = bench.editor
    names = tuple(e.layout.names) or (NO_OBJECT,)
    if tuple(tab.object.options) != names:
        tab.object.options = names
    shapes = shape_options(bench)
    if tuple(tab.new_shape.options) != shapes:
        tab.new_shape.options = shapes
    if e.selected is not None and tab.object.value != e.selected:
        tab.object.value = e.selected  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setter)
    if tab.fast is not None and bool(tab.fast.value) != bench.scene_view.fast:
        tab.fast.value = bench.scene_view.fast  # type: ignore[misc]  # (a dense scene switches it on)
    scene = e.ws.scene
    placed = ", ".join(f"{n}: {where(bench, n)}" for n in e.layout.names)
    rv = bench.roadmap_view
    drawn, shown = rv.lod_counts
    lod = f"  \n_edges: drawing {drawn:,} of {shown:,} (level of detail)_" if rv.lod_active else ""
    tab.summary.content = (f"**{scene.name}**: {len(scene.placements)} placements, {len(e.layout.names)} objects  \n"
                           f"{placed}{lod}")


def where(bench: Workbench, name: str) -> str:
    """'placement -> goal' of object `name` ('free' off the grid, '-' without a goal)."""
    p, pl = bench.editor.layout, bench.editor.ws.scene.placements
    at, to = p.placement_of.get(name), p.goals.get(name)
    now = "free" if at is None else pl[at].name
    goal = "-" if to is None else pl[to].name
    return f"{now} -> {goal}"
