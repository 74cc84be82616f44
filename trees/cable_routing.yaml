version: 1
name: cable_routing
description: >
  The paper's simplified cable routing (Fig. 10): robust grasp beside the raised clamp
  (fixture 1), follow along +y to a position, switch to a rigid grasp, place the cable on
  clip_b (fixture 2), switch back to following and follow along a second direction.
data:
  points:
    grasp_guess: [0.40, -0.41, 0.048]
    follow_to: [0.40, -0.10, 0.036]
    clip_b: [0.47, -0.16, 0.0]
  vectors:
    clip_b_slot: [0.2375, 0.9714, 0]  # clip_b's slot direction (yaw 1.3309 rad)
    leave_clip_b: [0, 1, 0.15]       # the second follow, away from clip_b along its slot
  constants:
    speed: 0.05
    # the V of both ParallelToVs and both follows: 30-100 deg between the gels, twice the
    # paper's 15-50 deg, the opening this demo's place and seat check were measured with
    # (until session 12 the controller turned each tip by theta). In the paper's V the light
    # rope is sensed better but is dragged out of the clip or not seated more often: 89
    # against 94 / 100 (docs/skills.md, session 12)
    v_min_deg: 30.0
    v_max_deg: 100.0
    v_default_deg: 60.0      # ParallelToV without tactile contact
    v_open_rate_deg_s: 40.0  # ParallelToV's opening
    v_adapt_rate_deg_s: 20.0 # FollowWhileHolding's shear / contact rule
# The episode distribution of `routing sweep` (paper Sec. IV: several DLOs, curved initial
# shapes, clamp and clip placed by hand within a few cm and degrees, an imprecise grasp
# guess). The layout is known to the controller (the grasp guess, the follow target and
# the clip's point and slot direction move with the clamp and the clip, `also:`); the grasp
# guess has its own error of up to 1 cm, the cable's shape and material are unknown.
randomize:
  cable.preset: {choice: [usb, rope, tube], p: [0.4, 0.3, 0.3]}
  cable.shape: {choice: [straight, random], p: [0.3, 0.7]}
  cable.max_curvature_1_m: {uniform: [2.0, 5.0]}
  cable.friction: {fraction: [-0.3, 0.3]}
  cable.bending_stiffness: {fraction: [-0.3, 0.3]}
  cable.mass: {fraction: [-0.2, 0.2]}
  clamp.position_m: {offset: [-1 cm, 1 cm], also: [points.grasp_guess, points.follow_to]}
  clamp.yaw_rad: {offset: [-3 deg, 3 deg]}
  clamp.height_m: {offset: [-3 mm, 3 mm], also: [points.grasp_guess]}
  fixtures.clip_b.position_m: {offset: [-1 cm, 1 cm], also: [points.clip_b]}
  fixtures.clip_b.yaw_rad: {offset: [-3 deg, 3 deg], also: [vectors.clip_b_slot, vectors.leave_clip_b]}
  data.points.grasp_guess: {offset: [[-1 cm, 1 cm], [-1 cm, 1 cm], [0, 0]]}
  sensor.noise_scale: {uniform: [0.8, 1.2]}
scene:
  cable: {preset: usb, length_m: 1.0}
  # drape: set: the cable was laid down bent (a stress-free 15 cm drop from the clamp), the
  # shape this demo's placing was measured on; with the default elastic drape the USB cable
  # reaches the table 29 cm out, at the clip, and the routing succeeds less (docs/skills.md,
  # session 9)
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05, drape: set}
  fixtures:
    # snap-in flap clip on a 35 mm post; it holds >= 1 N pulls (docs/scene.md); flaps
    # 3e-5 N m/rad (0.074 N to enter; the default 1e-4: 0.21 N)
    - {name: clip_b, position_m: [0.47, -0.16], yaw_rad: 1.3309, entrance: flaps, height_m: 0.035,
       flap_stiffness_nm_rad: 3.0e-5}
success:
  - seated_fixtures contains clip_b
  - cable_between_pads == true
  - grasp_arc_length_max_m >= 0.5    # ~0.35 m before placing + the second follow
  - followed_after_seated_m >= 0.15  # the second follow, after the cable was seated
run:
  max_time_s: 60
tree:
  sequence:
    - skill: RobustGrasp
      params: {point_m: $points.grasp_guess}
    - skill: ParallelToV
      params: {theta_min_deg: $constants.v_min_deg, theta_max_deg: $constants.v_max_deg,
               default_theta_deg: $constants.v_default_deg, rate_deg_s: $constants.v_open_rate_deg_s}
    - skill: FollowWhileHolding
      name: follow_to_position
      # close_below_mm 0: the V does not close on a low cable here (FollowWhileHolding's
      # default 7 mm): over the 100 episodes it gave the same 93 / 100, rope 80 then ending
      # out of the grasp with the tree's SUCCESS (docs/experiments.md, session 9)
      params: {direction: [0, 1, 0], speed_m_s: $constants.speed, target_m: $points.follow_to,
               close_below_mm: 0.0, theta_min_deg: $constants.v_min_deg,
               theta_max_deg: $constants.v_max_deg, theta_rate_deg_s: $constants.v_adapt_rate_deg_s}
    - skill: VToParallel
      params: {narrow_deg: 30.0}
      # narrow the V to 30 deg before closing: the walls lift a rope followed at a wider
      # angle towards the gel centres (closed from 52 deg it sat 5-6 mm below them and left
      # the grasp in the second press's draw; session 8, where the angles read half)
    - skill: PlaceOnFixture
      params: {fixture_m: $points.clip_b, slot_direction: $vectors.clip_b_slot, offset_m: 0.03, press_height_m: 0.022, carry_height_m: 0.08, press_s: 1.0,
               attempts: 2, pull_on: retry, pull_m: 0.06, pull_force_n: 0.6,
               dwell_height_m: 0.036, dwell_s: 1.0}
      # on the way down a 1 s hold level with the seat: the flaps close over a rope pressed
      # in there, which the press 13 mm lower levered back out (sweep ropes 45, 64, 76, 94;
      # session 8); a second press if the tactile slip check says "not seated", drawing the
      # cable up to 6 cm along the slot (until a 0.6 N pull) and back: a limp rope is only
      # pulled into the clip taut (3 cm / 0.3 N left ropes 11 and 83 on top; session 7)
    - skill: ParallelToV
      name: back_to_v
      params: {theta_min_deg: $constants.v_min_deg, theta_max_deg: $constants.v_max_deg,
               default_theta_deg: $constants.v_default_deg, rate_deg_s: $constants.v_open_rate_deg_s}
    - skill: FollowWhileHolding
      name: follow_second_direction
      params: {direction: $vectors.leave_clip_b, speed_m_s: $constants.speed, distance_m: 0.2,
               close_below_mm: 0.0, theta_min_deg: $constants.v_min_deg,
               theta_max_deg: $constants.v_max_deg, theta_rate_deg_s: $constants.v_adapt_rate_deg_s}
