version: 1
name: recovery
description: >
  Follow while holding; when the cable is lost (FollowWhileHolding fails), open the hand,
  re-grasp beside the clamp (where the cable is raised) and continue following to the
  target (up to 3 attempts).
scene:
  cable: {preset: usb, length_m: 1.0}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05}
success:
  - grasp_arc_length_max_m >= 0.5
run:
  max_time_s: 90
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
    - retry:
        selector:
          - skill: FollowWhileHolding
            params: {direction: [0, 1, 0], speed_m_s: 0.05, target_m: [0.40, 0.12, 0.036]}
          - sequence:
              - skill: OpenHand
              - skill: RobustGrasp
                name: regrasp
                params: {point_m: [0.40, -0.41, 0.048]}   # beside the clamp, where the cable is raised
              - skill: ParallelToV
                name: regrasp_v
              # recovered: fail this branch on purpose so that retry re-runs the follow
              - inverter: {skill: Wait, params: {duration_s: 0.1}}
      n: 3
