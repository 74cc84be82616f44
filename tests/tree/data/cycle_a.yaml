tree:
  sequence:
    - skill: Counter
    - include: cycle_b.yaml
