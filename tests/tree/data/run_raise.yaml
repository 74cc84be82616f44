# A skill raises at its third tick: FAILURE of that node, make_safe('open'), clean end.
name: run_raise
run:
  safe_policy: open
tree:
  sequence:
    - skill: MoveHand
      params: {q_rad: 0.6, duration_s: 0.02}
    - skill: Raise
      params: {at_tick: 3}
    - skill: Counter
  name: main
