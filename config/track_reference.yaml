# Reference floating-slab track of Hussein & Hunt (ICSV11, 2004), caption of Fig. 2.
# SI units. The rail beam stands for both rails of the track.
track:
  EI1: 10.0e6        # rail bending stiffness [N m^2] (10 MN m^2)
  m1: 100.0          # rail mass [kg/m]
  k1: 40.0e6         # rail pad stiffness [N/m^2] (40 MN/m per metre)
  c1: 20.0e3         # rail pad damping [N s/m^2] (20 kN s/m per metre)
  EI2: 1430.0e6      # slab bending stiffness [N m^2] (1430 MN m^2)
  m2: 3500.0         # slab mass [kg/m]
  k2: 50.0e6         # slab bearing stiffness [N/m^2] (50 MN/m per metre)
  c2: 50.0e3         # slab bearing damping [N s/m^2] (50 kN s/m per metre)
  L: 6.0             # slab length [m]
  slab_joints: free  # free: discrete precast slabs with free ends; continuous: no joints
