# The project's default scenario: the paper's two-cart benchmark (eq. 20), with
# the departures needed because the printed example does not work (docs/algorithm.md §12):
#  - the bank is designed by pole placement at A* = (z - 0.85)^7 for the printed
#    nominal stiffnesses (the printed Table 1 stabilises almost nothing);
#  - Λp = (z - 0.85)^4 is monic (filter_gain 1, printed 0.15^-4) and the n_d
#    weight in m_s² is 0 (printed 1), otherwise the estimator barely moves.
# Everything else is as printed. ROS 2 parameter-file layout: the shared
# parameters under /**, node-specific tuning under each node's name.
/**:
  ros__parameters:
    sample_time: 0.1            # Ts (s)
    plant_model:                # two carts, eq. (20)
      mass: 1.0                 # M (kg)
      friction: 0.0             # b (N s/m)
      omega: [0.04, 3.5]        # Ω, eq. (21) (N/m)
    subsets:                    # Ω_i = [lower_i, upper_i], one per candidate
      lower: [0.04, 0.08, 0.165, 0.25, 0.39, 0.70, 1.30]
      upper: [0.09, 0.19, 0.29, 0.45, 0.90, 1.70, 3.5]
    bank:
      design: pole_placement    # D0(θ_i) R_i + N0(θ_i) S_i = (z - pole)^7
      nominal: [0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0]
      pole: 0.85
    reference:                  # square wave y_m, starting high
      low: 0.0
      high: 1.0
      period: 60.0              # s
    cases:
      ideal:
        noise_variance: 0.0
        noise_clip_sigma: 3.0
        input_delay: 0          # samples
        signal: sum             # switching signal (14)
      noisy:
        noise_variance: 0.01    # white input noise d, clipped to ±3σ
        noise_clip_sigma: 3.0
        input_delay: 1          # the unmodeled delay τ = Ts
        signal: max_average     # switching signal (15)
    scenario:                   # one run; the scripts override these
      scheme: multi-amc         # multi-amc | amc | appc
      theta: 0.05               # true stiffness θ* (N/m)
      case: ideal               # ideal | noisy
      seed: 0
      duration: 100.0           # s
/**/plant:
  ros__parameters:
    initial_state_range: 0.5    # cart positions (m) and velocities (m/s) ~ U[-r, r]
/**/supervisor:
  ros__parameters:
    estimator:
      gain: 0.5                 # Γ
      delta0: 0.99              # δ0
      nd_weight: 0.0            # w in m_s² = 1 + φ² + w n_d (printed: 1)
      filter_pole: 0.85         # Λp = filter_gain (z - filter_pole)^4
      filter_gain: 1.0          # printed: 0.15^-4 = 1975.31
    switching:
      hysteresis: 0.05          # h
      initial_index: 7          # i0 (1-based)
    amc:
      initial_estimate: 1.77    # θ(0) of the single estimator (AMC, APPC)
/**/controller:
  ros__parameters:
    appc:                       # χ = D0(θ_t) R_t + N0(θ_t) S_t of candidate t
      target_candidate: 5
      target_theta: 0.5
