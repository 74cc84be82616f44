# Every node keyword of the tree language once (tests/tree/test_loader.py checks the types).
version: 1
name: all_constructs
data:
  constants:
    offset: 5 cm
blackboard:
  ready: true
tree:
  sequence:
    - selector:
        - skill: AlwaysFail
        - skill: Counter
          params: {n: 2}
      memory: false
    - fallback:
        - skill: Counter
      name: fb
    - parallel:
        - skill: Counter
          name: c1
        - skill: Counter
          name: c2
          params: {n: 4}
      policy: one
    - retry:
        skill: Counter
      n: 3
    - repeat:
        skill: Counter
        params: {n: 1}
      n: 2
    - timeout:
        skill: Counter
      s: 500 ms
    - inverter:
        skill: AlwaysFail
    - one_shot:
        skill: Counter
      policy: on_success
    - guard:
        skill: WriteValue
        params: {value: $constants.offset}
        ports: {out: "{offset}"}
      while: "{ready} == true"
    - guard: {skill: Counter}
      while: {skill: CheckValue, params: {expected: 0.05}, ports: {value: "{offset}"}}
      name: guard_skill
    - success_is_failure: {skill: AlwaysFail}
    - failure_is_success: {skill: AlwaysFail}
    - success_is_running: {skill: Counter}
    - failure_is_running: {skill: AlwaysFail}
    - running_is_success: {skill: AlwaysRunning}
    - running_is_failure: {skill: AlwaysRunning}
    - pass_through: {skill: Counter}
    - skill: CheckValue
      params: {expected: 0.05}
      ports: {value: "{offset}"}
  name: root
  memory: true
