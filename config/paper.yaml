# The study's parameters (Table 5.1) with the defaults of MODEL.md, as a ROS 2 parameter file.
# Every node, the in-process engine and the launcher read this file; a scenario overlay from
# config/scenarios/ goes on top. Per-DoF entries are [x, y, phi]; a single value sets all three.
/**:
  ros__parameters:
    run:
      dt: 1.0e-4                # s, forward-Euler step (the study's ode1 at 10 kHz)
      t_stop: 4.0               # s
      state_bound: 1.0          # m or rad: a pose coordinate beyond this is a divergence
      rig: none                 # none: transfer_node + exp_node; stewart: stewart_driver stands for both
      exchange_every: 1         # samples N between exchanges, T_x = N dt (MODEL.md 12); 1 is the study's loop
    world:
      g: 9.81                   # m/s^2
    excitation:
      a_x: 0.015                # m
      a_y: 0.005                # m
      a_phi: 0.19634954084936207  # rad, pi/16
      f_d: 0.25                 # Hz
    num:
      m: 9.6187                 # kg, m_NUM
      r: 0.01                   # m, r_NUM
      x_0: 0.0                  # m
      y_0: 0.0835               # m
      phi_0: 0.39269908169872414  # rad, pi/8
      k_p: [10000.0, 10000.0, 100.0]   # N/m, N/m, N m/rad
      k_d: [75.0, 75.0, 5.0]           # N s/m, N s/m, N m s/rad
    exp:
      m: 0.3813                 # kg, m_EXP
      l: 0.03                   # m, l_EXP
      a: 0.005                  # m
      x_0: 0.0358               # m, printed 0.358 in Table 5.1 (a typo); the run starts from the solved equilibrium
      y_0: 0.01                 # m, also the vertical excitation's y_EXP,0
      phi_0: 0.3581             # rad
      k_p_par: 8650.0           # N/m
      k_d_par: 10.0             # N s/m
      k_p_per: 1000000.0        # N/m
      k_d_per: 500.0            # N s/m
      k_p_rot: 0.5              # N m/rad
      k_d_rot: 0.01             # N m s/rad
      l_0: 0.071                # m
    contact:                    # Geyer & Herr 2010, body weight 80 kg
      k_y: 784800.0             # N/m, ten times 784.8 N / 0.01 m, as in the study
      v_y_max: 0.03             # m/s
      k_x: 7848.0               # N/m, 784.8 N / 0.1 m
      v_x_max: 0.03             # m/s
      mu_sl: 0.8
      mu_st: 0.9
      v_lim: 0.01               # m/s
    transfer:
      mode: lag                 # lag | ideal
      f_n: [10.0, 10.0, 10.0]   # Hz
      zeta: [0.7, 0.7, 0.7]
      delay: [0, 0, 0]          # samples
    npc:
      enabled: true
      normalization: absolute   # absolute | signed
      epsilon: 1.0e-9           # W
      g_p: [800.0, 800.0, 800.0]
      t_lp: [0.05, 0.05, 0.05]  # s
      t_d: [0.005, 0.005, 0.05] # s
    compensation:               # tracking compensation before the actuator (MODEL.md 14); none: the study's loop
      method: none              # none | inverse | lead | ats | ilc
      model:                    # the nominal actuator the compensator knows (never transfer.*)
        f_n: [10.0, 10.0, 10.0] # Hz
        zeta: [0.7, 0.7, 0.7]
        delay: [0.0, 0.0, 0.0]  # s
      bandwidth: [100.0, 100.0, 100.0]  # Hz, inverse: low-pass of the correction (at most 1/(2 pi T_x))
      lead:
        time: [0.0223, 0.0223, 0.0223]  # s, 2 zeta/omega of the nominal lag
        order: 1                # 1-3
      ats:
        window: 0.5             # s, exponential least-squares window
        warmup: 0.2             # s of nominal coefficients first
        regularization: 1.0e-3  # ridge towards the nominal coefficients, relative to the data
        a0_min: 0.5
        a0_max: 2.0
        a1_max: 0.1             # s
        a2_max: 0.01            # s^2
      ilc:                      # iterative learning control over trials (MODEL.md 14)
        correction: ''          # a .npy of the correction per exchange (x, y, phi); '' none
        base: lead              # none | lead | inverse: the feedback compensator within each trial
        identify: true          # fit the actuator's lag after each trial, for the next (model.*, lead.time)
        gain: [0.3, 0.3, 0.3]   # learning gain on the nominal lag's inverse of the error
        q_bandwidth: 40.0       # Hz, zero-phase Q-filter
        bound: [0.01, 0.01, 0.1]  # m, m, rad
    ros:
      frame_id: world
      timeout: 5.0              # s without an expected input before a node stops the run
      startup_timeout: 60.0     # s for discovery and the loop's first round (while the nodes start)
      wait_for_recorder: true   # false when starting the nodes by hand without a recorder
      record_batch: 50          # samples per burst on the record-only topics (1: publish each at once)
      live_every: 100           # under the launcher: record-only topics live every 100th exchange (all in the bag)
      pin_cpus: true            # on a machine with fewer CPUs than processes, keep loop neighbours on one CPU
      run_id: ''                # by hand: -p ros.run_id:=NAME on every process keeps another run's samples out
      idle_timeout: 15.0        # s without a sample before the recorder gives up (above ros.timeout)
    stewart:                    # the Stewart platform (MODEL.md 13); its geometry is a plausible small rig
      r_b: 0.25                 # m, base joint radius
      r_p: 0.15                 # m, platform joint radius
      alpha_b: 0.3490658503988659   # rad, 20 deg between the base joints of a pair
      alpha_p: 0.3490658503988659   # rad, 20 deg between the platform joints of a pair
      h_0: 0.4                  # m, home height of the top plate, level
      d_s: 0.04                 # m, sensor frame above the top plate
      d_ip: 0.06                # m, interface point above the top plate
      stroke: 0.08              # m, +- about the home leg length
      v_leg_max: 0.5            # m/s
      f_leg_max: 2000.0         # N
      m_adaptor: 0.2            # kg, centre at the IP
      p_mount: [-0.017, 0.0, 0.529]   # m, world origin in the base frame: the study's IP trajectory around home
      phi_offset: 0.19634954084936207 # rad, pi/16: the middle of the study's angle range is level
      servo: lag                # lag | cascade
      f_n: 10.0                 # Hz, lag servo
      zeta: 0.7                 # lag servo
      delay: 0                  # samples, the legs' setpoints late by this before their servo (either servo)
      k_pos: 44.879895051282765 # 1/s, cascade position P = omega/(2 zeta)
      k_vel: 175.92918860102841 # N s/m, cascade velocity PI = 2 zeta omega m_leg
      k_i_vel: 1759.2918860102842 # N/m, = k_vel c_leg/m_leg (its zero cancels the friction pole)
      k_force: 1.0              # cascade force PI
      k_i_force: 2000.0         # 1/s, = k_force/tau_drive (force loop bandwidth 2000 rad/s)
      m_leg: 2.0                # kg, moving mass of a leg
      c_leg: 20.0               # N s/m, viscous friction of a leg
      tau_drive: 0.0005         # s, drive force time constant
      f_drive_max: 3000.0       # N, drive force saturation
      fk_tol: 1.0e-12           # m
      fk_iterations: 50
      cond_max: 100.0           # 1-norm condition number of J: 43 at home, at most 46 on the study's runs
      sensor_offset_force: [0.0, 0.0, 0.0]    # N, in S
      sensor_offset_torque: [0.0, 0.0, 0.0]   # N m, in S
      sensor_noise_force: 0.0   # N, standard deviation
      sensor_noise_torque: 0.0  # N m
      sensor_quantum_force: 0.0 # N, 0: none
      sensor_quantum_torque: 0.0 # N m
      sensor_seed: 0
      reply_timeout: 1.0        # s, udp backend: a setpoint's reply later than this is a fault (silent controller)
      move_timeout: 1.0         # s, udp backend: a move's reply later than this is a fault
      lifecycle_timeout: 5.0    # s, udp backend: configure, activate, hold, deactivate answered within this
      move_period: 0.01         # s, the driver's moves outside the loop (ramps, settling) 100 per second
      connect_timeout: 30.0     # s, udp backend: wait this long for a controller that does not listen yet
      backend: sim              # sim | udp://HOST:PORT (rig_emulator or a real controller)
    safety:                     # the supervisor (docs/SAFETY.md): warn beyond warn_ratio of a hold bound
      enabled: true
      chain: false              # true: the virtual chain's transfer block checks too (off: its divergence is a finding)
      warn_ratio: 0.8           # warn at 80 % of a hold bound
      leg_ratio: 0.9            # leg hold bounds at 90 % of stewart.stroke, v_leg_max, f_leg_max (abort at 100 %)
      workspace: [0.05, 0.05, 0.6]        # m, m, rad from the IP's start: hold (the study's runs reach 0.026, 0.019, 0.39)
      workspace_hard: [0.06, 0.06, 0.7]   # m, m, rad: abort
      force: 400.0              # N, |F| hold (the study's runs reach 151 N, without NPC)
      force_hard: 600.0         # N, |F| abort
      moment: 20.0              # N m, |M_z| hold (the study's runs reach 10.2 N m, without NPC)
      moment_hard: 30.0         # N m, |M_z| abort
      data_age: 0.02            # s, older sensor data is stale: abort
      ramp_time: 2.0            # s, each ramp (home to the first command, back to home)
    realtime:
      enabled: false            # true: exchange j released no earlier than t_0 + j T_x (absolute deadlines)
      late_limit: 10            # consecutive late exchanges that stop the run (hold)
      policy: fifo              # fifo | rr | batch | default; fifo and rr fall back (reason in the summary)
      priority: 50              # 1-99 for fifo and rr
      lock_memory: true         # mlockall(MCL_CURRENT | MCL_FUTURE)
      freeze_gc: true           # gc.freeze() and gc.disable() around the loop
