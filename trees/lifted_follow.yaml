version: 1
name: lifted_follow
description: >
  Paper Sec. IV-C-4: lift the cable and follow it along a direction that is oblique to the
  line to the fixed end (whose position the controller does not know). Compare tactile
  feedback on (P control of the tips' rotation, gripping angle) and off (open loop).
params:
  tactile: true
scene:
  cable: {preset: usb, length_m: 1.0}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05}
success:
  - cable_between_pads == true
  - grasp_arc_length_max_m >= 0.35
run:
  max_time_s: 40
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
    - skill: FollowWhileHolding
      params: {direction: [0.5, 1, 0.8], speed_m_s: 0.05, distance_m: 0.4, tactile: "${params.tactile}"}
