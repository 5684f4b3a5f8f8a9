# The paper's boom (Table 1) on a 3-axis hub: J_hub = diag(1000, 1000, 1250) kg m^2, the boom along +B1 rooted
# at R_sc = 1 m, the sun fixed in B along +B2 (normal to the boom, on its +B2 face), so that the incident flux
# and the bending equal the planar boom preset's: 2 atan2(qz, qw), wz and Tz are its theta, theta_dot and T_TID.
# Every name is documented in docs/spacecraft.md.
/**/plant:
  ros__parameters:
    hub:
      J_hub: [1000.0, 0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 0.0, 1250.0]
    appendages:
      names: [boom]
      boom:
        kind: boom
        root: [1.0, 0.0, 0.0]
        axis: [1.0, 0.0, 0.0]
        normal: [0.0, 1.0, 0.0]
        L: 7.5
        rhoA: 0.087
        EI: 84.0
        m_tip: 1.5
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
      frame: body
      direction: [0.0, 1.0, 0.0]
      S0: 1367.0
      mode: sunrise
      sunrise_time: 0.0
    initial:
      omega: [0.0, 0.0, 0.0]
      quaternion: [1.0, 0.0, 0.0, 0.0]
    sim:
      dt: 0.01
      duration: 600.0
