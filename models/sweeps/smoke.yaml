# smoke: the pipeline on the explore scenario's ellipsoid, explored for 4 s and for 8 s (two
# reconstructions of different accuracy), each executed open loop and closed on motion capture:
# four cells in two tasks, a few minutes on two cores (dxgrip sweep smoke --out smoke.csv).
description: "the ellipsoid 30 x 25 x 22 mm explored 4 s and 8 s, open and closed loop (mocap)"
base:
  object: "ellipsoid:0.03,0.025,0.022"
  goal_rpy_deg: [0, 0, 30]
grid:
  explore_duration: [4.0, 8.0]
  closed_loop: ["off", mocap]
seed: 0
