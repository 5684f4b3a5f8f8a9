# Two solar-array wings on +-B2 and a 3 m magnetometer boom along -B1 (the paper's Bi-STEM tube with a 0.5 kg
# magnetometer at its tip), on the hub and wings of two_wing.yaml.  The sun is fixed in N; sunrise at t = 0.  Every name is documented in docs/spacecraft.md.
/**/plant:
  ros__parameters:
    hub:
      J_hub: [900.0, 0.0, 0.0, 0.0, 700.0, 0.0, 0.0, 0.0, 1100.0]
    appendages:
      names: [wing_pos, wing_neg, mag_boom]
      wing_pos:
        kind: panel
        root: [0.0, 1.0, 0.0]
        axis: [0.0, 1.0, 0.0]
        normal: [0.28, 0.0, 0.96]
        L: 7.5
        rhoA: 1.77
        EI: 817.0
        m_tip: 0.0
        zeta: 0.001
        N_modes: 5
        thermal:
          model: honeycomb_panel
          alpha_cte: 2.3e-05
          absorptivity: 0.79
          emissivity: 0.81
          emissivity_lower: 0.86
          rho: 36.8
          k: 1.5
          c: 921.0
          t_core: 0.009525
          t_face: 0.000254
      wing_neg:
        kind: panel
        root: [0.0, -1.0, 0.0]
        axis: [0.0, -1.0, 0.0]
        normal: [-0.28, 0.0, 0.96]
        L: 7.5
        rhoA: 1.77
        EI: 817.0
        m_tip: 0.0
        zeta: 0.001
        N_modes: 5
        thermal:
          model: honeycomb_panel
          alpha_cte: 2.3e-05
          absorptivity: 0.79
          emissivity: 0.81
          emissivity_lower: 0.86
          rho: 36.8
          k: 1.5
          c: 921.0
          t_core: 0.009525
          t_face: 0.000254
      mag_boom:
        kind: boom
        root: [-1.0, 0.0, 0.0]
        axis: [-1.0, 0.0, 0.0]
        normal: [0.0, 0.0, 1.0]
        L: 3.0
        rhoA: 0.087
        EI: 84.0
        m_tip: 0.5
        zeta: 0.001
        N_modes: 5
        thermal:
          model: boom_tube
          tau_model: eq2
          alpha_cte: 1.69e-05
          absorptivity: 0.3
          emissivity: 0.13
          rho: 8026.0
          k: 16.6
          c: 502.0
          R_tube: 0.00953
          h_wall: 0.000203
    sun:
      frame: inertial
      direction: [0.6, 0.0, 0.8]
      S0: 1367.0
      mode: sunrise
      sunrise_time: 0.0
    initial:
      omega: [0.0, 0.0, 0.0]
      quaternion: [1.0, 0.0, 0.0, 0.0]
    sim:
      dt: 0.01
      duration: 600.0
