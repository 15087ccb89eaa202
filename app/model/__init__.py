"""The workbench's model: the edited problem and its rules, the solver session, plan replay. No viser here.

- `editor.Editor`: the problem editor (add/remove objects, goals, random problems, drags and drops, the
  selected object's best transfer path, scene files), telling an `EditorListener` what changed
- `rules`: where an object may stand (walls, boards, overlaps, snapping); the only shape-aware code
- `layout.Layout`: the edited problem as plain data; `latest.Latest`: drag coalescing
- `session.SolverSession`: LRS/sLRS stepped on the edited problem; `replay.Replay`: a solved plan's frames
- `compare.compare`: LRS vs sLRS on the edited problem
"""

from slrs_app.model.editor import Editor, EditorListener
from slrs_app.model.latest import Latest
from slrs_app.model.layout import Layout
from slrs_app.model.replay import Replay, Timeline, plan_timeline
from slrs_app.model.rules import PoseRefused
from slrs_app.model.session import SolverSession

__all__ = ["Editor", "EditorListener", "Latest", "Layout", "PoseRefused", "Replay", "SolverSession", "Timeline",
           "plan_timeline"]
