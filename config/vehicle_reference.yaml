# Reference half vehicle of Hussein & Hunt (ICSV11, 2004), caption of Fig. 6. SI units.
vehicle:
  M1: 7000.0       # sprung mass [kg]
  M2: 4000.0       # unsprung mass [kg]
  ku: 1500.0e3     # suspension stiffness [N/m] (1500 kN/m)
  zeta: 0.1        # suspension damping ratio [-] (the paper also shows 0.5)
  kH: null         # linearised Hertzian contact stiffness [N/m]; null = rigid contact
  g: 9.81          # gravitational acceleration [m/s^2]
