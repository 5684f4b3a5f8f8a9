# solar_panel preset of Johnston & Thornton (Table 1); every name is documented in docs/parameters.md.
# Regenerate with: python -m thermal_attitude.model.loader config
/**/plant:
  ros__parameters:
    hub:
      I_hub: 1250.0
      R_sc: 1.0
    appendage:
      L: 7.5
      rhoA: 1.77
      EI: 817.0
      m_tip: 0.0
      zeta: 0.001
      zeta_modes: []
      damping: modal
      N_modes: 5
    thermal:
      model: honeycomb_panel
      tau_model: eq2
      S0: 1367.0
      alpha_cte: 2.3e-05
      absorptivity: 0.79
      emissivity: 0.81
      emissivity_lower: 0.86
      rho: 36.8
      k: 1.5
      c: 921.0
      R_tube: 0.00953
      h_wall: 0.000203
      t_core: 0.009525
      t_face: 0.000254
      L_char: 0.01
      dT_ss: 10.0
      M_Tss: 1.0
      rho_face: 2700.0
      c_face: 896.0
      emissivity_inner: 0.0
      fd_cells: 0
      fd_dt: 0.0
      fd_initial: uniform
      fd_T0: 200.0
    sun:
      mode: sunrise
      sunrise_time: 0.0
      events:
      - 0.0
      ramp: 0.0
      altitude: 500000.0
      beta_deg: 0.0
      start_phase_deg: 180.0
      shadow: conical
    sim:
      dt: 0.01
      duration: 600.0
    node:
      publish_rate: 50.0
      real_time_factor: 1.0
      publish_clock: auto
      max_lag: 0.0
      autostart: true
      lockstep: false
      lockstep_timeout: 1.0
      stop_time: 0.0
      frame_id: body
      reference_frame_id: inertial
      max_flux: 20000.0
      max_torque: 1000.0
      max_stamp_lead: 1.0
      torque_timeout: 0.0
      telemetry_reliability: best_effort
      telemetry_depth: 5
      diagnostics_period: 1.0
    log:
      mcap_path: ''
      compression: zstd
      topics: []
    rerun:
      mode: 'off'
      url: ''
      path: ''
      grpc_port: 9876
      web_port: 9090
      bind: 127.0.0.1
