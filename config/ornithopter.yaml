# The paper's ornithopter (Tables 1-3), in the one schema that serves
#   orni-aero ... -c config/ornithopter.yaml
#   ros2 run orni_aero aero_node --ros-args --params-file config/ornithopter.yaml
# Units are in the key names; angles in degrees at this edge only.
/**:
  ros__parameters:
    wing:
      span_m: 0.4
      root_chord_m: 0.08
      planform: semi_elliptical     # semi_elliptical | rectangular | tapered | table
      taper_ratio: 0.5              # tip/root chord, planform: tapered
      chord_table_m: [0.08, 0.08]   # root-to-tip chords, planform: table
      n_strips: 20
    airfoil:                        # Liebeck LPT, Table 2
      alpha0_deg: 0.5
      eta_s: 0.98
      cmac: 0.025
      alpha_stall_max_deg: 13.0
      alpha_stall_min_deg: -13.0
      xi: 0.0                       # Prouty's delay; not given by the paper
      cd_cf: 1.98
      skin_friction: true
    mass:
      weight_kg: 0.040
      wing_areal_density_kg_m2: 0.0
    kinematics:                     # Table 3's optimum
      frequency_hz: 4.0
      airspeed_m_s: 7.0
      flap_amplitude_deg: 30.0
      twist_rate_deg_per_m: 33.0
      body_pitch_deg: 4.0
      wing_pitch_deg: 0.0
      twist_phase_deg: 90.0
      flap_mean_deg: 0.0
      flap_harmonics: []            # [k, h_k, p_k_deg, ...], e.g. [2.0, 0.085, 0.0]
    air:
      density_kg_m3: 1.225
      viscosity_pa_s: 1.81e-5
    model:
      variant: seed                 # seed | delaurier1993
      n_time_steps: 100
      lift_factor: 1.0              # the flown aircraft's lift over the model's (identify)
    power:                          # Kurdi's treatment of negative power
      alpha_e: 0.0
      beta_e: 0.0
    body:
      drag_area_m2: 5.0e-4          # Cd*A of the body without wings (assumed)
    drive:                          # motor, gearbox, crank (identify fits them)
      efficiency: 0.0               # shaft over electrical power; 0: no drive configured
      idle_power_w: 0.0             # electrical = shaft / efficiency + idle
    optimizer:                      # the paper's Section 4 and Table 3
      objective: max_thrust         # max_thrust | min_power | max_efficiency
      free_variables: [frequency_hz, airspeed_m_s, flap_amplitude_deg,
                       twist_rate_deg_per_m, body_pitch_deg, twist_phase_deg]
      frequency_hz_bounds: [0.5, 10.0]
      frequency_hz_initial: 2.5
      airspeed_m_s_bounds: [2.0, 15.0]
      airspeed_m_s_initial: 5.0
      flap_amplitude_deg_bounds: [10.0, 50.0]
      flap_amplitude_deg_initial: 20.0
      twist_rate_deg_per_m_bounds: [10.0, 50.0]
      twist_rate_deg_per_m_initial: 20.0
      body_pitch_deg_bounds: [2.0, 15.0]
      body_pitch_deg_initial: 2.0
      twist_phase_deg_bounds: [-90.0, 90.0]
      twist_phase_deg_initial: 0.0
      min_lift_to_weight: 1.0       # L >= W
      efficiency_constraint: true   # 0 < eta < 1
      efficiency_margin: 0.001
      tolerance: 1.0e-6
      max_iterations: 100
      multistart: 4                 # extra Latin-hypercube starts
      seed: 0
      niceness: 10                  # optimizer_node yields the CPU to aero_node
    tracker:                        # the onboard flap tracker (aero_node, replay)
      angle_noise_deg: 0.5
      min_amplitude_deg: 3.0
      min_frequency_hz: 0.5
      max_frequency_hz: 20.0
      frequency_rate_hz_per_s: 0.07  # filter: how fast a frequency ramp may change
      max_gap_s: 0.25
      cycle_tolerance: 0.005
      harmonics: 3                  # harmonics of the stroke tracked (0: a sinusoid)
      gate_sigmas: 6.0              # a sample this far from the tracked stroke is rejected
    inputs:
      flap_joint: flap
      frame_id: base_link           # body axes (REP 103)
      wind_frame_id: wind           # wind axes: x thrust, z lift
      input_thread: true            # sensor inputs on their own thread (CPU at 500 Hz)
      wakeup_interval_s: 0.004      # its wake-ups at most every 4 ms, each taking all waiting
      flap_warn_timeout_s: 0.05
      flap_error_timeout_s: 0.2
      airspeed_warn_timeout_s: 0.5
      airspeed_error_timeout_s: 2.0
      imu_timeout_s: 1.0
      velocity_timeout_s: 1.0
      air_data_timeout_s: 5.0
      republish_rate_hz: 0.0        # mavlink.url set: the decoded inputs too, at most this often
      max_future_s: 0.5             # a stamp further ahead of the clock is rejected
      max_past_s: 5.0               # ... and one further behind
    calibration:                    # lift factor and drag area from the accelerometer
      time_constant_s: 30.0
      apply: false                  # publish the calibrated lift while the fit is trusted
      lift_factor_range: [0.5, 2.0] # a fit outside is refused, never applied
      gate_sigmas: 4.0              # a cycle further from the fit is set aside
    synthetic:                      # make-log and demo: the truth aircraft
      lift_factor: 1.0
      drag_area_m2: 5.0e-4
      drive_efficiency: 0.0         # 0: no battery in the log
      idle_power_w: 0.0
      battery_voltage_v: 7.4
    diagnostics:
      accelerometer_warn_share: 0.1
      min_airspeed_m_s: 2.0
      max_reduced_frequency: 1.5
      max_flap_amplitude_deg: 60.0
      max_sideslip_deg: 10.0        # a vane's sideslip beyond it: outside the envelope
      stall_warn_fraction: 0.3
      lift_margin_warn: 0.0
      rate_hz: 1.0
      mean_rate_hz: 10.0
    mavlink:                        # aero_node (url set), mavlink_bridge, orni-aero replay
      url: "-"                      # udpin:0.0.0.0:14550 | tcp:host:port | /dev/ttyACM0,921600 | log file
      flap_source: servo:1          # servo:N | named:NAME | rpm:N
      actuator_instance: -1         # PX4 actuator_outputs instance; -1: the first with servo N
      system_id: 0                  # 0: the first vehicle seen
      component_id: 0               # 0: any
      source_system: 0              # the node's own system id; 0: the vehicle's
      source_component: 191         # MAV_COMP_ID_ONBOARD_COMPUTER
      servo_pwm_min_us: 1000.0
      servo_pwm_max_us: 2000.0
      servo_angle_min_deg: -45.0
      servo_angle_max_deg: 45.0
      gear_ratio: 1.0               # rpm source: motor revolutions per flap cycle
      crank_amplitude_deg: 30.0
      crank_mean_deg: 0.0
      max_time_jump_s: 5.0          # a longer jump of a log's clock starts a new segment
      replay_rate: 1.0              # times real time; 0: as fast as possible
      request_streams: true         # HEARTBEAT and stream requests (false: listen only)
      stream_rates: ["flap:200", "ATTITUDE:50", "VFR_HUD:10", "SCALED_IMU:50",
                     "SCALED_PRESSURE:10"]   # MESSAGE:HZ; flap: the flap source's
      time_stamps: autopilot        # autopilot (time_boot_ms/time_usec) or receive
      log_time_stamps: logged       # a .tlog replayed: logged, or autopilot (as live)
      forward_url: "-"              # e.g. udpout:127.0.0.1:14550: every message both ways
      forward_to_autopilot: true    # false: forward_url's endpoint only listens
      udp_peers: "-"                # udpin: HOST:PORT,... heard beside the autopilot's
      signing:                      # MAVLink 2 signing of every frame the node sends
        key_file: "-"               # a passphrase or 64 hex digits in a file; "-": unsigned
        link_id: 0
        require_signed: false       # true: unsigned frames in are dropped, counted
    telemetry:                      # aero_node on a live link: the estimates to the pilot
      rate_hz: 2.0                  # NAMED_VALUE_FLOAT of the cycle means; 0: none (AERO_TLM_RATE)
      max_bytes_per_s: 640.0        # a rate that needs more is refused at start
      stall_warning: 0.3            # STATUSTEXT when the stalled share exceeds this
      statustext_min_interval_s: 5.0
