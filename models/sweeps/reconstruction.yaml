# reconstruction: how a reconstruction's error degrades execution, the paper's open question
# (§VI): three ellipsoids drawn at random, each explored for 4, 8 and 16 s (reconstructions of
# different accuracy), the 20 deg tilt + 30 deg turn planned on each and executed open loop and
# closed on motion capture: 18 cells in 9 tasks, about a quarter of an hour on two cores.
description: "3 random ellipsoids explored 4, 8 and 16 s, tilt 20 + turn 30 open and closed (mocap)"
base:
  goal_rpy_deg: [20, 0, 30]
grid:
  explore_duration: [4.0, 8.0, 16.0]
  closed_loop: ["off", mocap]
random:
  count: 3
  ellipsoid_semi_axes: [0.020, 0.032]
  ellipsoid_max_aspect: 1.5
seed: 1
