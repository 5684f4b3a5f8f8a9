# boom preset of Johnston & Thornton (Table 1); every name is documented in README.md
plant:
  ros__parameters:
    hub:
      I_hub: 1250.0
      R_sc: 1.0
    appendage:
      L: 7.5
      rhoA: 0.087
      EI: 84.0
      m_tip: 1.5
      zeta: 0.001
      N_modes: 5
    thermal:
      model: boom_tube
      tau_model: eq2
      S0: 1367.0
      alpha_cte: 1.69e-05
      absorptivity: 0.3
      emissivity: 0.13
      emissivity_lower: 0.86
      rho: 8026.0
      k: 16.6
      c: 502.0
      R_tube: 0.00953
      h_wall: 0.000203
      t_core: 0.009525
      t_face: 0.000254
      L_char: 0.01
      dT_ss: 10.0
      M_Tss: 1.0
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
