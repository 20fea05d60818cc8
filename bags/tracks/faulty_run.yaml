# Track layout of the bag faulty_run (written by fst-make-bags (fst_ros.sim)).
# Floating-slab sections, chainage in m; slab length 6 m; joint_m = chainage of one slab joint.
sections:
- name: fst_faulty
  start_m: 5030.0
  end_m: 5870.0
  joint_m: 5030.0
