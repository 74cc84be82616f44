# A reusable subtree: write a value into its own namespace, then check it; move the hand.
params:
  value_m: ~          # required
  hand_q_rad: 0.3
tree:
  sequence:
    - skill: WriteValue
      params: {value: $params.value_m}
      ports: {out: "{local}"}
    - skill: CheckValue
      params: {expected: $params.value_m}
      ports: {value: "{local}"}
    - skill: MoveHand
      params: {q_rad: $params.hand_q_rad, duration_s: 0.05}
      ports: {hand_q_rad: "{hand}"}
  name: move
