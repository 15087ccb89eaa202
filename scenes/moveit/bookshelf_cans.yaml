# Planning scene exported from the lab's scene editor (moveit_msgs/PlanningScene, ROS 2 YAML).
# Frame: world. A two-level bookshelf turned 10 degrees about z, cans on its boards, a vase on top.
name: bookshelf_cans
robot_state:
  joint_state: {header: {frame_id: world}, name: [], position: [], velocity: [], effort: []}
  is_diff: true
robot_model_name: ur5
fixed_frame_transforms: []
allowed_collision_matrix: {entry_names: [], entry_values: [], default_entry_names: [], default_entry_values: []}
link_padding: []
link_scale: []
object_colors: []
world:
  collision_objects:
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: bookshelf
    pose: {position: [0.4, 0.06, 0.0], orientation: [0.0, 0.0, 0.0871557, 0.9961947]}
    primitives:
    - {type: 1, dimensions: [0.3, 0.84, 0.2]}
    - {type: 1, dimensions: [0.3, 0.8, 0.02]}
    - {type: 1, dimensions: [0.3, 0.84, 0.02]}
    - {type: 1, dimensions: [0.3, 0.02, 0.64]}
    - {type: 1, dimensions: [0.3, 0.02, 0.64]}
    - {type: 1, dimensions: [0.02, 0.84, 0.64]}
    primitive_poses:
    - {position: [0.15, 0.0, 0.1], orientation: [0.0, 0.0, 0.0, 1.0]}
    - {position: [0.15, 0.0, 0.51], orientation: [0.0, 0.0, 0.0, 1.0]}
    - {position: [0.15, 0.0, 0.83], orientation: [0.0, 0.0, 0.0, 1.0]}
    - {position: [0.15, 0.41, 0.52], orientation: [0.0, 0.0, 0.0, 1.0]}
    - {position: [0.15, -0.41, 0.52], orientation: [0.0, 0.0, 0.0, 1.0]}
    - {position: [0.31, 0.0, 0.52], orientation: [0.0, 0.0, 0.0, 1.0]}
    operation: 0
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: can_0
    pose: {position: [0.44, 0.3514, 0.2554], orientation: [0.0, 0.0, 0.0871557, 0.9961947]}
    primitives: [{type: 3, dimensions: [0.11, 0.024]}]
    primitive_poses: [{position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}]
    operation: 0
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: can_1
    pose: {position: [0.4886, 0.0756, 0.2454], orientation: [0.0, 0.0, 0.0871557, 0.9961947]}
    primitives: [{type: 3, dimensions: [0.09, 0.022]}]
    primitive_poses: [{position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}]
    operation: 0
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: can_2
    pose: {position: [0.4643, 0.2135, 0.5754], orientation: [0.0, 0.0, 0.0871557, 0.9961947]}
    primitives: [{type: 3, dimensions: [0.11, 0.024]}]
    primitive_poses: [{position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}]
    operation: 0
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: can_3
    pose: {position: [0.5373, -0.2001, 0.5654], orientation: [0.0, 0.0, 0.0871557, 0.9961947]}
    primitives: [{type: 3, dimensions: [0.09, 0.022]}]
    primitive_poses: [{position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}]
    operation: 0
  - header: {stamp: {sec: 0, nanosec: 0}, frame_id: world}
    id: vase
    pose: {position: [0.5911, -0.1602, 0.93], orientation: [0.0, 0.0, 0.0, 1.0]}
    primitives: [{type: 3, dimensions: [0.18, 0.045]}]
    primitive_poses: [{position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}]
    operation: 0
  octomap: {header: {frame_id: world}, origin: {position: [0.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}, octomap: {header: {frame_id: world}, binary: true, id: OcTree, resolution: 0.05, data: []}}
is_diff: false
