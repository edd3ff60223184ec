# warehouse-fleet: the warehouse hall (maps/warehouse.yaml, the two pickers and their net)
# flown by eight UAS (issue 17): four pads at the bottom wall (WS 9-12) and four at the
# top (WS 13-16, uascollab's choice); each UAS flies to the pad across the hall, mirrored,
# so that the routes cross in the aisles and the cross aisle; uas-8 flies the
# warehouse's delivery 7 -> 8. The pickers draw their aisle from R_H(start) with the seed.
# Cells are 1-based [x, y].
name: warehouse-fleet
description: The warehouse hall with eight UAS crossing between pads at the bottom and top walls
seed: 3
grid: {map: maps/warehouse.yaml, cell_size: 1.0}
workstations:
  - {id: 1, cell: [3, 4]}
  - {id: 2, cell: [3, 20]}
  - {id: 3, cell: [11, 10]}
  - {id: 4, cell: [27, 14]}
  - {id: 5, cell: [11, 15]}
  - {id: 6, cell: [27, 10]}
  - {id: 7, cell: [27, 3]}
  - {id: 8, cell: [26, 22]}
  - {id: 9, cell: [5, 2]}
  - {id: 10, cell: [11, 2]}
  - {id: 11, cell: [17, 2]}
  - {id: 12, cell: [22, 2]}
  - {id: 13, cell: [4, 22]}
  - {id: 14, cell: [10, 22]}
  - {id: 15, cell: [16, 22]}
  - {id: 16, cell: [21, 22]}
# Each picker chooses one of two aisles (a conflict) and dwells there; the UAS moves
# 7 -> 8 and then stays at the office.
petri:
  transitions: [h1_3, h1_4, h2_5, h2_6, c3, c4, c5, c6, u7_8, c8u, u9_16, u10_15, u11_14, u12_13, u13_12, u14_11, u15_10]
  human_arcs:
    - [1, h1_3]
    - [h1_3, 3]
    - [1, h1_4]
    - [h1_4, 4]
    - [2, h2_5]
    - [h2_5, 5]
    - [2, h2_6]
    - [h2_6, 6]
    - [3, c3]
    - [c3, 3]
    - [4, c4]
    - [c4, 4]
    - [5, c5]
    - [c5, 5]
    - [6, c6]
    - [c6, 6]
  uas_arcs:
    - [7, u7_8]
    - [u7_8, 8]
    - [8, c8u]
    - [c8u, 8]
    - [9, u9_16]
    - [u9_16, 16]
    - [10, u10_15]
    - [u10_15, 15]
    - [11, u11_14]
    - [u11_14, 14]
    - [12, u12_13]
    - [u12_13, 13]
    - [13, u13_12]
    - [u13_12, 12]
    - [14, u14_11]
    - [u14_11, 11]
    - [15, u15_10]
    - [u15_10, 10]
  marking:
    human: {1: 1, 2: 1}
    uas: {7: 1, 9: 1, 10: 1, 11: 1, 12: 1, 13: 1, 14: 1, 15: 1}
humans:
  - {name: picker-1, start: 1, destination: null, departure_step: 0, dwell_steps: 30, motion: {model: paper, distraction: 0.2}}
  - {name: picker-2, start: 2, destination: null, departure_step: 0, dwell_steps: 30, motion: {model: paper, distraction: 0.2}}
uas:
  - {name: uas-1, start: 9, goal: 16, departure_step: 0}
  - {name: uas-2, start: 10, goal: 15, departure_step: 1}
  - {name: uas-3, start: 11, goal: 14, departure_step: 2}
  - {name: uas-4, start: 12, goal: 13, departure_step: 0}
  - {name: uas-5, start: 13, goal: 12, departure_step: 1}
  - {name: uas-6, start: 14, goal: 11, departure_step: 2}
  - {name: uas-7, start: 15, goal: 10, departure_step: 0}
  - {name: uas-8, start: 7, goal: 8, departure_step: 0}
fidelity: corrected
clock:
  dt: 5.0
  max_steps: 120
perception:
  d: 1
  n_p: 10
  N_p: 5
  intention_model: paper
planner:
  n_tau: 20
  gamma: 0.95
  c0: 200.0
  c_g: -100.0
  c_obs: 1000.0
  region_margin: 5
  full_state_set: false
safety:
  rule5_supervisor: current
  # Within-step clearance (docs/fleet.md): the reachable-set layer's shield checks each
  # UAS move's straight segment against every human's predicted moves (exact segment
  # distance, >= 0.5 m + margin_m); `mode: paper` keeps the MNS shield alone, which
  # lets a human step into the cell a UAS is leaving (passes at 0.41-0.45 m).
  mode: reachable
  mns_shield: true
