# A small warehouse made for uascollab (not from the paper): a 30 m x 24 m hall read from
# a ROS map_server map (maps/warehouse.yaml + .pgm, drawn by scripts/make_warehouse_map.py
# at 0.25 m per pixel) and aggregated onto 1 m cells: a cell is blocked if any occupied
# pixel falls in it. Three rows of racks split by a cross aisle, four pillars and an office
# with a door. Two pickers leave the packing stations for the aisles while the UAS flies
# from its charging pad to the office. Cells are 1-based [x, y]; cell x spans the map
# frame's metres [x - 1, x].
name: warehouse
description: A warehouse hall from a ROS occupancy map; two pickers and a UAS delivery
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
# Each picker chooses one of two aisles (a conflict) and dwells there; the UAS moves
# 7 -> 8 and then stays at the office.
petri:
  transitions: [h1_3, h1_4, h2_5, h2_6, c3, c4, c5, c6, u7_8, c8u]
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
  marking:
    human: {1: 1, 2: 1}
    uas: {7: 1}
humans:
  - {name: picker-1, start: 1, destination: 4, departure_step: 0, dwell_steps: 30, motion: {model: paper, distraction: 0.2}}
  - {name: picker-2, start: 2, destination: 6, departure_step: 0, dwell_steps: 30, motion: {model: paper, distraction: 0.2}}
uas:
  start: 7
  goal: 8
  z0: 1.0
  vehicle: {mass: 0.03, inertia: [1.43e-05, 1.43e-05, 2.89e-05]}
  control_rate_hz: 100.0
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
  mns_shield: true
