# paper-fleet: the paper's Section V workplace (grid, obstacles, 33 workstations, the five
# humans and their Petri net) flown by a fleet of three UAS (issue 17).
#
# Routes (uascollab's choice, not the paper's): uas-a 21 -> 22 (the paper's UAS), uas-b
# 23 -> 22 (north to south, a goal shared with uas-a), uas-c 12 -> 19 (east to west,
# crossing uas-b's route). Rule 5 binds between the UAS and the humans at WS 22: h4
# dwells 2 steps at WS 14 and then, by the net, goes on to 22 (h14_22) or stays (c14), and
# from 22 to 15 (h22_15, added here); with a UAS landed at 22 a second UAS may not land
# while h4 is on its way to or at 22 (M_U + M_H <= 2), and with two UAS landed h4 waits.
name: paper-fleet
description: "The paper's Section V workplace with three UAS: crossing routes and a goal (WS 22) shared by two UAS and a human"
seed: 7
grid: {n_x: 50, n_y: 50, cell_size: 1.0}
# Reconstruction: the paper draws red discs (Fig. 7) without giving their positions.
obstacles:
  discs:
    - {centre: [13, 13], radius: 1.6}
    - {centre: [7, 11], radius: 1.2}
    - {centre: [20, 10], radius: 1.5}
    - {centre: [28, 11], radius: 1.8}
    - {centre: [33, 21], radius: 3.0}
    - {centre: [12, 31], radius: 2.5}
    - {centre: [40, 12], radius: 3.5}
    - {centre: [41, 38], radius: 3.5}
    - {centre: [26, 45], radius: 2.5}
    - {centre: [5, 40], radius: 2.5}
    - {centre: [46, 23], radius: 2.0}
    - {centre: [22, 25], radius: 1.5}
workstations:
  - {id: 1, cell: [10, 19], reconstruction: true}
  - {id: 2, cell: [16, 16], reconstruction: true}
  - {id: 3, cell: [25, 9], reconstruction: true}
  - {id: 4, cell: [3, 10], reconstruction: true}
  - {id: 5, cell: [14, 21], reconstruction: true}
  - {id: 6, cell: [10, 3], reconstruction: true}
  - {id: 7, cell: [16, 2], reconstruction: true}
  - {id: 8, cell: [9, 7], reconstruction: true}
  - {id: 9, cell: [15, 11], reconstruction: true}
  - {id: 10, cell: [19, 4], reconstruction: true}
  - {id: 11, cell: [2, 7], reconstruction: true}
  - {id: 12, cell: [26, 16], reconstruction: true}
  - {id: 13, cell: [31, 3], reconstruction: true}
  - {id: 14, cell: [24, 3], reconstruction: true}
  - {id: 15, cell: [22, 20], reconstruction: true}
  - {id: 16, cell: [17, 21], reconstruction: true}
  - {id: 17, cell: [8, 25], reconstruction: true}
  - {id: 18, cell: [30, 14], reconstruction: true}
  - {id: 19, cell: [4, 22], reconstruction: true}
  - {id: 20, cell: [27, 7], reconstruction: true}
  - {id: 21, cell: [6, 15]}
  - {id: 22, cell: [21, 6]}
  - {id: 23, cell: [20, 30], reconstruction: true}
  - {id: 24, cell: [15, 36], reconstruction: true}
  - {id: 25, cell: [25, 36], reconstruction: true}
  - {id: 26, cell: [20, 42], reconstruction: true}
  - {id: 27, cell: [12, 46], reconstruction: true}
  - {id: 28, cell: [34, 28], reconstruction: true}
  - {id: 29, cell: [40, 30], reconstruction: true}
  - {id: 30, cell: [46, 36], reconstruction: true}
  - {id: 31, cell: [44, 44], reconstruction: true}
  - {id: 32, cell: [36, 46], reconstruction: true}
  - {id: 33, cell: [30, 40], reconstruction: true}
# Reconstruction of Fig. 3: human conflicts at WS 1-5 (the R_H sets above), cyclic dwell
# tasks at WS 6-20, sequential moves 14 -> 22, 20 -> 22 and 26 -> 27, a dependency 16 + 17 ->
# 23, a concurrency 23 -> {24, 25} joined by 24 + 25 -> 26; the UAS's sequential move
# 21 -> 22, a cyclic task at 22 and a patrol ring 22 -> 28 -> ... -> 33 -> 22.
petri:
  transitions: [h1_6, h1_11, h1_16, h2_7, h2_12, h2_17, h3_8, h3_13, h3_18, h4_9, h4_14, h4_19, h5_10, h5_15, h5_20, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15, c16, c17, c18, c19, c20, h14_22, h20_22, h26_27, d16_17, f23, j24_25, u21_22, c22u, u22_28, u28_29, u29_30, u30_31, u31_32, u32_33, u33_22, u23_22, u12_19, h22_15]
  human_arcs:
    - [1, h1_6]
    - [h1_6, 6]
    - [1, h1_11]
    - [h1_11, 11]
    - [1, h1_16]
    - [h1_16, 16]
    - [2, h2_7]
    - [h2_7, 7]
    - [2, h2_12]
    - [h2_12, 12]
    - [2, h2_17]
    - [h2_17, 17]
    - [3, h3_8]
    - [h3_8, 8]
    - [3, h3_13]
    - [h3_13, 13]
    - [3, h3_18]
    - [h3_18, 18]
    - [4, h4_9]
    - [h4_9, 9]
    - [4, h4_14]
    - [h4_14, 14]
    - [4, h4_19]
    - [h4_19, 19]
    - [5, h5_10]
    - [h5_10, 10]
    - [5, h5_15]
    - [h5_15, 15]
    - [5, h5_20]
    - [h5_20, 20]
    - [6, c6]
    - [c6, 6]
    - [7, c7]
    - [c7, 7]
    - [8, c8]
    - [c8, 8]
    - [9, c9]
    - [c9, 9]
    - [10, c10]
    - [c10, 10]
    - [11, c11]
    - [c11, 11]
    - [12, c12]
    - [c12, 12]
    - [13, c13]
    - [c13, 13]
    - [14, c14]
    - [c14, 14]
    - [15, c15]
    - [c15, 15]
    - [16, c16]
    - [c16, 16]
    - [17, c17]
    - [c17, 17]
    - [18, c18]
    - [c18, 18]
    - [19, c19]
    - [c19, 19]
    - [20, c20]
    - [c20, 20]
    - [14, h14_22]
    - [h14_22, 22]
    - [20, h20_22]
    - [h20_22, 22]
    - [26, h26_27]
    - [h26_27, 27]
    - [16, d16_17]
    - [17, d16_17]
    - [d16_17, 23]
    - [23, f23]
    - [f23, 24]
    - [f23, 25]
    - [24, j24_25]
    - [25, j24_25]
    - [j24_25, 26]
    - [22, h22_15]
    - [h22_15, 15]
  uas_arcs:
    - [21, u21_22]
    - [u21_22, 22]
    - [22, c22u]
    - [c22u, 22]
    - [22, u22_28]
    - [u22_28, 28]
    - [28, u28_29]
    - [u28_29, 29]
    - [29, u29_30]
    - [u29_30, 30]
    - [30, u30_31]
    - [u30_31, 31]
    - [31, u31_32]
    - [u31_32, 32]
    - [32, u32_33]
    - [u32_33, 33]
    - [33, u33_22]
    - [u33_22, 22]
    - [23, u23_22]
    - [u23_22, 22]
    - [12, u12_19]
    - [u12_19, 19]
  marking:
    human: {1: 1, 2: 1, 3: 1, 4: 1, 5: 1}
    uas: {21: 1, 23: 1, 12: 1}
# h1, h2, h3, h5: the destination is drawn from R_H(start) with the seed (a campaign
# varies their routes); h4 goes to 14, then by the net to 22 (Rule 5 at 22), then to 15.
humans:
  - {name: h1, start: 1, destination: null, departure_step: 0, dwell_steps: 40, motion: {model: paper, distraction: 0.2}}
  - {name: h2, start: 2, destination: null, departure_step: 0, dwell_steps: 40, motion: {model: paper, distraction: 0.2}}
  - {name: h3, start: 3, destination: null, departure_step: 0, dwell_steps: 40, motion: {model: paper, distraction: 0.2}}
  - {name: h4, start: 4, destination: 14, departure_step: 0, dwell_steps: 2, motion: {model: paper, distraction: 0.2}}
  - {name: h5, start: 5, destination: null, departure_step: 0, dwell_steps: 40, motion: {model: paper, distraction: 0.2}}
# The fleet: uas is a list (name, start, goal, optional priority, departure step, and the
# single UAS's fields). Vehicles: the Crazyflie 2.0's (RotorPy).
uas:
  - {name: uas-a, start: 21, goal: 22, departure_step: 0}
  - {name: uas-b, start: 23, goal: 22, departure_step: 0}
  - {name: uas-c, start: 12, goal: 19, departure_step: 2}
# Reconstruction: the paper gives dt = 5 s only.
# Every choice where the library departs from the printed equations: 'corrected'
# (default) or 'paper' (the printed equations; docs/simulation.md). Each is also a key of
# its block below (perception.heat_aligned, perception.prior_weight,
# perception.intention_window, safety.mns_shield); unset, the preset decides.
fidelity: corrected
clock:
  dt: 5.0          # Δt, seconds per discrete step
  max_steps: 200   # step budget of a run
perception:
  d: 1             # MNS degree the estimator assumes (Eq. 14); walkers: humans[].motion.mns_degree
  n_p: 10          # distraction window (Eq. 15), steps
  N_p: 5           # intention window (Eq. 17), steps
  intention_model: paper
planner:
  n_tau: 20
  gamma: 0.95
  c0: 200.0
  c_g: -100.0
  c_obs: 1000.0
  region_margin: 5
  full_state_set: false
  slip: 0.1        # stochastic-mdp baseline only
safety:
  # 'current' (Rule 5 at entry) or 'synthesized' (the Petri net's UAS-only supervisor).
  rule5_supervisor: current
  # Within-step clearance (docs/fleet.md): the reachable-set layer's shield checks each
  # UAS move's straight segment against every human's predicted moves (exact segment
  # distance, >= 0.5 m + margin_m); `mode: paper` keeps the MNS shield alone, which
  # lets a human step into the cell a UAS is leaving (passes at 0.41-0.45 m).
  mode: reachable
  # mns_shield (an addition to the paper, docs/simulation.md): the UAS never enters a
  # cell a human may occupy at the next step. Unset: on with fidelity corrected, off
  # with fidelity paper.
