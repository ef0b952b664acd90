# Named planning scenarios (drake_dxgrip.planners.scenario.PlanningScenario; every field is
# documented there, the YAML rules in drake_dxgrip.yaml_loading).
#
#   dxgrip plan --scenario NAME [--out plan.json] [--plot plan.png]

# The paper's corridor: an ellipsoid rolled 1 m along a corridor, turned a quarter turn and tilted.
# The paper's planning problem (section IV, Extension 1): an ellipsoid with principal axes
# 30, 30 and 20 cm rolled along a corridor 55 cm wide and 25 cm high.  Upright, it is 20 cm
# tall; under the 25 cm ceiling its short axis may tilt at most 42 degrees from vertical.
# The goal needs both translation along the corridor (1 m) and reorientation (a quarter turn
# about the vertical and a 20 degree tilt).
#
#   dxgrip plan --scenario paper_corridor --out plan.json --plot plan.png
paper_corridor:
  object: ellipsoid:0.15,0.15,0.10
  obstacles:
    corridor: {width: 0.55, height: 0.25}
  start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
  goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
  tolerance: {position: 0.01, angle_deg: 3.6}   # 1 % of 1 m and of a full turn
  planner: {time_limit: 30.0, seed: 0}
