# The runner on the real MuJoCo backend: the scene reaches the sim, metrics come back.
name: sim_smoke
scene:
  cable: {preset: rope, length_m: 0.6}
  fixtures:
    - {name: clip_a, position_m: [0.45, 0.05]}
run: {max_time_s: 3}
success:
  - cable_preset == rope
  - seated_fixtures excludes clip_a
  - sim_time_s >= 0.5
tree:
  sequence:
    - skill: MoveHand
      params: {q_rad: 0.3, duration_s: 0.5}
      ports: {hand_q_rad: "{hand}"}
    - skill: Counter
      params: {n: 10}
  name: main
