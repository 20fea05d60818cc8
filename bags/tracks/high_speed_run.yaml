# Track layout of the bag high_speed_run (written by fst-make-bags (fst_ros.sim)).
# Floating-slab sections, chainage in m; slab length 6 m; joint_m = chainage of one slab joint.
sections:
- name: fst_high_speed
  start_m: 21500.0
  end_m: 24500.0
  joint_m: 21500.0
