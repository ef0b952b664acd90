# The tests' sweep (tests/test_sweep.py): a sphere explored for 4 s and turned 30 deg about the
# pad normal open loop, and the same explored for 1 s, too little to plan on (a failed cell).
description: "a sphere explored 4 s (runs) and 1 s (fails before planning), open loop"
base:
  object: "sphere:0.022"
  goal_rpy_deg: [0, 0, 30]
  closed_loop: "off"
grid:
  explore_duration: [4.0, 1.0]
