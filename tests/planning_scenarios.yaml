# Test scenarios of the rolling planner (drake_dxgrip.planners.scenario.PlanningScenario);
# tests/test_scenario.py loads them.  A planning scenario has no valid all-defaults form (the
# object and the goal are required), so the test compares OneOfEverything with
# PlanningScenario() field by field.

# Every field of the schema set to a value other than its default: test_scenario.py fails for a
# new field that has no example here.
OneOfEverything:
  object: ellipsoid:0.15,0.12,0.10
  obstacles:
    corridor: {width: 0.6, height: 0.3}
    boxes: [{center: [0.5, 0.25, 0.05], size: [0.1, 0.1, 0.1]}]
    workspace: {center: [0.2, 0.0], radius: 1.5}
  start: {contact: [0.0, 0.05], rpy_deg: [0, 0, 10]}
  goal: {contact: [0.6, 0.0], rpy_deg: [0, 10, 30]}
  tolerance: {position: 0.01, angle_deg: 3.6}
  planner: {time_limit: 20.0, seed: 1, max_moves: 10000, method: direct, objective: feasible,
            optimisation_time_limit: 5.0, optimisation_steps: 40}
