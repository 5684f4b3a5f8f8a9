# A LEO spacecraft with two solar-array wings on +-B2, each the paper's honeycomb panel (Table 1, 7.5 m x 1 m).
# The wings are canted by 16.3 degrees about their axes in opposite senses (normals (+-0.28, 0, 0.96)), so that a
# sun above the B1-B2 plane heats them unequally and their bending gives a net torque.  The sun is fixed in N;
# at t = 0 the spacecraft leaves eclipse (sunrise).  Every name is documented in docs/spacecraft.md.
/**/plant:
  ros__parameters:
    hub:
      J_hub: [900.0, 0.0, 0.0, 0.0, 700.0, 0.0, 0.0, 0.0, 1100.0]
    appendages:
      names: [wing_pos, wing_neg]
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
