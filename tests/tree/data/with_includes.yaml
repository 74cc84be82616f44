# Two instances of the same subtree in their own namespaces; 'hand' is wired to the parent.
name: with_includes
data:
  waypoints:
    above_clip: {position_m: [0.45, 0.05, 0.10], rpy_deg: [180, 0, 0]}
scene:
  cable: {preset: usb, length_m: 1.0}
  fixtures:
    - {name: clip_a, position_m: [0.45, 0.05]}
success:
  - hand_q0_rad >= 0.35
  - {metric: seated.fixture_2, op: "==", value: true}
run:
  max_time_s: 10
  log_blackboard: ["{hand}", "{left/local}"]
tree:
  sequence:
    - include: sub_move.yaml
      name: left
      params: {value_m: "${scene.fixtures.clip_a.position_m.0}"}
      ports: {hand: "{hand}"}
    - include: sub_move.yaml
      name: right
      params: {value_m: 2 cm, hand_q_rad: 0.4}
      ports: {hand: "{hand}"}
  name: main
