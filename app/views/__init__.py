"""Thin viser views: each draws one part of the workbench and has narrow update methods (like viser's ViserUrdf).

- `scene.SceneView`: shelf, robot, objects with their drag gizmos and goal ghosts, placement markers
- `roadmap.RoadmapView`: the roadmap's edges as gripper paths coloured by SPITE label, and the best path
- `tree.TreeView`: the search tree beside the shelf; `camera`: the initial view and where the tree stands
- `colors`: what to send so colours render as the legends say
"""
