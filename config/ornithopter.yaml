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
    air:
      density_kg_m3: 1.225
      viscosity_pa_s: 1.81e-5
    model:
      variant: seed                 # seed | delaurier1993
      n_time_steps: 100
    power:                          # Kurdi's treatment of negative power
      alpha_e: 0.0
      beta_e: 0.0
