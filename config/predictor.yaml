# Defaults of the fst_ros predictor node (ROS 2 parameters file: --params-file works with it).
# Physical parameters come from track_file / vehicle_file (config/track_reference.yaml and
# config/vehicle_reference.yaml by default) and are exposed as track.* and vehicle.* too.
# Keyed /**/fst_predictor: it applies to the node in any namespace (-r __ns:=/train1); a key
# without "/" (fst_predictor:) would apply in the root namespace only.
/**/fst_predictor:
  ros__parameters:
    track_file: ""               # track YAML; empty = config/track_reference.yaml
    vehicle_file: ""             # vehicle YAML; empty = config/vehicle_reference.yaml
    train_file: ""               # train YAML (train: section); empty = the half vehicle above
    position_reference: leading_wheelset  # position = chainage of wheelset 1 | car_centre
    layout_file: ""              # floating-slab sections YAML; empty = floating slab everywhere
    joint_chainage_m: 0.0        # [m] chainage of a slab joint (when no layout file)
    track_frame: track           # frame_id of inputs and outputs (x = chainage, z up)
    input_mode: separate         # separate (speed + position topics) | odometry (odom topic)
    input_reliability: best_effort   # QoS of the input subscriptions: best_effort | reliable
    table_file: ""               # harmonic table .npz; empty = cache (~/.cache/fst_ros/tables)
    table_max_speed_kmh: 120.0   # [km/h] highest table speed (when the table is built)
    table_step_kmh: 1.0          # [km/h] table speed step
    table_harmonics: 0           # [-] harmonics S; 0 = chosen for table_tolerance
    table_tolerance: 1.0e-4      # [-] contact-force truncation tolerance, fraction of (M1+M2)g
    table_workers: 0             # [-] processes for building the table; 0 = all CPUs
    speed_tol_mps: 0.01          # [m/s] re-solve the coupling when the speed moved this much
    quasi_steady_tol: 1.0e-3     # [-] flag predictions whose estimated quasi-steady error
                                 #     exceeds this fraction of (M1+M2)g; 0 = no check
    stale_timeout_s: 0.5         # [s] an input older than this is stale
    reorder_timeout_s: 0.2       # [s] longest wait of a position for the speed stamped at or
                                 #     after it (separate inputs); 0 = no wait
    max_position_jump_m: 5.0     # [m] |dx - v dt| above this is reported as a position jump
    diagnostics_period_s: 1.0    # [s] period of /diagnostics
    record_bag: ""               # directory of the MCAP bag to record; empty = no recording
    hardware_id: ""              # hardware_id of the /diagnostics statuses; empty = node's FQN
    autostart: true              # configure + activate at start; false = wait for lifecycle
    roughness:                   # rail roughness (layout sections with a roughness_file)
      enabled: true              # add the roughness part where a section names a profile
      table_file: ""             # roughness table .npz; empty = cache (built when missing)
      lambda_min_m: 0.1          # [m] shortest wavelength of the roughness table (when built)
      lambda_max_m: 6.0          # [m] longest roughness wavelength kept
    invert:                      # the force of the loaded slabs on the tunnel invert
      enabled: true              # publish invert/slab_forces and invert/total_force
      table_file: ""             # invert table .npz; empty = cache (filled as needed)
      build: auto                # auto (node: startup, replay: lazy) | startup | lazy
