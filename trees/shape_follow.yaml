version: 1
name: shape_follow
description: >
  Paper Sec. IV-B: a stiff cable with both ends fixed (clamp and far-end clamp at 5 cm,
  random planar curve), held lightly in parallel; move along it steered by the tactile
  in-hand pose until the far end.
scene:
  cable: {preset: power, length_m: 0.3, shape: random, seed: 4, max_curvature_1_m: 6.0}
  clamp: {position_m: [0.40, -0.30], yaw_rad: 1.5708, height_m: 0.05, hold_far_end: true}
success:
  - grasp_arc_length_max_m >= 0.22
run:
  max_time_s: 40
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.26, 0.048], f_grip_n: 0.5, max_gap_m: 0.015}
    - skill: ShapeFollow
      params: {end_m: [0.383, 0.0, 0.054], end_tolerance_m: 0.04, speed_m_s: 0.02, gap_m: 0.009, f_grip_n: 0.3}
