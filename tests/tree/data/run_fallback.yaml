# With on_exception: continue, the raising branch just fails and the fallback succeeds.
name: run_fallback
run:
  on_exception: continue
tree:
  selector:
    - skill: Raise
    - skill: Counter
      params: {n: 2}
  name: main
