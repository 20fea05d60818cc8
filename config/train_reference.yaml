# Reference metro car (fst_ros issue 12) and the train made of such cars. SI units.
# Both rails are one beam, so every load is a whole wheelset. Wheelsets are numbered 1..4 from
# the front of each car; the car moves towards increasing chainage. Static wheelset load:
# (32000/4 + 3000/2 + 1500) * 9.81 = 107910 N, the half vehicle's (M1 + M2) g.
train:
  body_mass: 32000.0            # car body mass [kg]
  body_pitch_inertia: 1.6e6     # car body pitch moment of inertia about its centre [kg*m^2]
  bogie_mass: 3000.0            # mass of one bogie frame [kg]
  bogie_pitch_inertia: 2000.0   # pitch moment of inertia of one bogie frame [kg*m^2]
  wheelset_mass: 1500.0         # unsprung mass of one wheelset [kg]
  primary_stiffness: 2.4e6      # primary suspension per wheelset [N/m]
  primary_damping: 2.0e4        # primary suspension per wheelset [N*s/m]
  secondary_stiffness: 0.8e6    # secondary suspension per bogie [N/m]
  secondary_damping: 4.0e4      # secondary suspension per bogie [N*s/m]
  bogie_half_distance: 6.3      # bogie centres +-6.3 m from the car centre [m]
  axle_half_distance: 1.2       # axles +-1.2 m from their bogie centre [m]
  kH: null                      # linearised Hertzian contact stiffness per wheelset [N/m]; null = rigid
  g: 9.81                       # gravitational acceleration [m/s^2]
  n_cars: 1                     # number of cars in the train [-]
  car_length: 18.0              # distance between adjacent car centres (length over couplers) [m]
