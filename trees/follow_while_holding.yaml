version: 1
name: follow_while_holding
description: >
  Paper Sec. IV-C: grasp the USB cable beside the raised clamp, form the V, follow it
  0.5 m along +y of W at 0.05 m/s with the cable held in the V.
data:
  constants:
    speed: 0.05
    distance: 0.5
scene:
  cable: {preset: usb, length_m: 1.0}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05}
success:
  - fraction_between_pads >= 0.6
  - cable_between_pads == true
  - grasp_arc_length_max_m >= 0.5
run:
  max_time_s: 40
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
    - skill: FollowWhileHolding
      params: {direction: [0, 1, 0], speed_m_s: $constants.speed, distance_m: $constants.distance}
