# The simulator's 12 open-loop training end points (bip_ros.sim.protocol.TRAINING_END_POINTS):
# hand positions (m, robot base frame) solved on the simulated arm (seed 0, 6 muscles kept at
# rest per trajectory). sim_training.yaml is made from this file by
#   bip-ros trajectories --from-end-points sim_training_end_points.yaml --out sim_training.yaml
# (test/unit/test_trajectory_library.py checks that the two agree).
format: bip_ros.end_points
version: 1
t_start_s: 1.0
ramp_s: 3.0
duration_s: 10.0
seed: 0
n_constant: 6
end_points:
  - {id: T01, hand_xyz_m: [0.33, -0.30, -0.24]}
  - {id: T02, hand_xyz_m: [0.33, -0.30, -0.14]}
  - {id: T03, hand_xyz_m: [0.33, -0.30, -0.04]}
  - {id: T04, hand_xyz_m: [0.33, -0.16, -0.24]}
  - {id: T05, hand_xyz_m: [0.33, -0.16, -0.14]}
  - {id: T06, hand_xyz_m: [0.33, -0.16, -0.04]}
  - {id: T07, hand_xyz_m: [0.46, -0.30, -0.24]}
  - {id: T08, hand_xyz_m: [0.46, -0.30, -0.14]}
  - {id: T09, hand_xyz_m: [0.46, -0.30, -0.04]}
  - {id: T10, hand_xyz_m: [0.46, -0.16, -0.24]}
  - {id: T11, hand_xyz_m: [0.46, -0.16, -0.14]}
  - {id: T12, hand_xyz_m: [0.46, -0.16, -0.04]}
