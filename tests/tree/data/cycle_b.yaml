tree:
  sequence:
    - include: cycle_a.yaml
