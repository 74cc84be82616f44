version: 1
name: shape_follow
description: >
  Paper Sec. IV-B: with both cable ends fixed (raised clamp + clip at the far end), hold the
  cable lightly in parallel and move along it, steered by the tactile in-hand pose, until
  the far end. UNTESTED in sim (see docs/skills.md).
scene:
  cable: {preset: power, length_m: 0.6}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05}
  fixtures:
    - {name: far_end, position_m: [0.40, 0.13], yaw_rad: 1.5708}
success:
  - grasp_arc_length_max_m >= 0.45
run:
  max_time_s: 60
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048], f_grip_n: 0.5}
    - skill: ShapeFollow
      params: {end_m: [0.40, 0.10, 0.03], speed_m_s: 0.02, gap_m: 0.008, f_grip_n: 0.3}
