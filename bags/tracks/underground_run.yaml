# Track layout of the bag underground_run_odom (written by fst-make-bags (fst_ros.sim)).
# Floating-slab sections, chainage in m; slab length 6 m; joint_m = chainage of one slab joint.
sections:
- name: fst_underground
  start_m: 450.0
  end_m: 1152.0
  joint_m: 450.0
