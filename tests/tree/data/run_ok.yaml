# End-to-end run on the fake backend: count, write/check through the blackboard, move the hand.
name: run_ok
blackboard:
  target: 0.25
run:
  max_time_s: 5
  log_blackboard: ["{count}", "{target}"]
success:
  - "hand_q0_rad >= 0.4"
  - seated.fixture_2 == true
tree:
  sequence:
    - skill: Counter
      params: {n: 5}
      ports: {count: "{count}"}
    - skill: CheckValue
      params: {expected: 25 cm}
      ports: {value: "{target}"}
    - timeout:
        skill: MoveHand
        params: {q_rad: 0.5, duration_s: 0.2}
      s: 1.0
  name: main
