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

# A gripper-sized reorientation: an ellipsoid turned a quarter turn inside one pad.
# The workspace is a disk of 18 mm radius (a fingerpad of DxGrip-II); the ellipsoid (semi-axes
# 30, 25 and 22 mm) starts upright at its centre and must end turned (roll-pitch-yaw 90, 0, 30
# degrees) back at the centre.  Tilting it 90 degrees moves the contact a quarter meridian
# (37 mm) along the object, wider than the pad, while the contact must end where it started:
# only loops can do it.  The local-local planner fails (its quanta need ~10^4 moves); the
# direct method plans it.
#
#   dxgrip plan --scenario pad_reorient --plot pad.png
pad_reorient:
  object: ellipsoid:0.030,0.025,0.022
  obstacles:
    workspace: {center: [0.0, 0.0], radius: 0.018}
  start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
  goal: {contact: [0.0, 0.0], rpy_deg: [90, 0, 30]}
  tolerance: {position: 0.001, angle_deg: 1.0}
  planner: {method: direct, time_limit: 120.0, seed: 0, optimisation_time_limit: 20.0}
