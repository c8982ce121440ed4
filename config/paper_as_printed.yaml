# Every value as printed in the paper (Section 6), including the Table 1 bank,
# the printed stability intervals Θ_i, Λp = ((z - 0.85)/0.15)^4 and the n_d
# weight 1. It does NOT work: scripts/verify_bank.py shows that C1..C6
# stabilise no θ and C7 only θ >= 2.49, and the printed estimator scaling
# freezes adaptation (docs/algorithm.md §12). Shipped so that anyone can check.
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
      design: coefficients      # Table 1: S_i = s_i1 z^3 + ... + s_i4, R_i = z^3 + r_i1 z^2 + ...
      numerators:
        c1: [146.257, -428.616, 419.360, -136.999]
        c2: [79.779, -233.668, 228.558, -74.668]
        c3: [43.739, -128.102, 125.361, -40.997]
        c4: [31.680, -92.798, 90.877, -29.757]
        c5: [22.632, -66.341, 65.092, -21.380]
        c6: [19.309, -56.746, 56.013, -18.571]
        c7: [17.744, -54.669, 57.372, -20.436]
      denominators:
        c1: [1.0, -2.464, 2.038, -0.563]
        c2: [1.0, -2.457, 2.026, -0.559]
        c3: [1.0, -2.446, 2.010, -0.553]
        c4: [1.0, -2.435, 1.994, -0.547]
        c5: [1.0, -2.411, 1.958, -0.533]
        c6: [1.0, -2.323, 1.830, -0.485]
        c7: [1.0, -1.865, 1.187, -0.252]
      accept_failed_checks: true  # run it although scripts/verify_bank.py fails it
      printed_intervals:        # Θ_i of Table 1 (open/closed ends not kept)
        lower: [0.04, 0.07, 0.16, 0.23, 0.37, 0.65, 1.07]
        upper: [0.12, 0.23, 0.42, 0.603, 0.95, 2.05, 3.5]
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
      nd_weight: 1.0            # w in m_s² = 1 + φ² + w n_d, eq. (10)
      filter_pole: 0.85         # Λp = filter_gain (z - filter_pole)^4
      filter_gain: 1975.3086419753085  # 0.15^-4, eq. (25)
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
