# The delay-robust scenario: config/two_cart.yaml plus three departures chosen by
# scripts/ablation.py (criterion and numbers in results/ablation.md; why in docs/noisy_case.md):
#  - subsets Ω_i proposed by `scripts/verify_bank.py --delay 1 --propose`: each
#    lies inside its candidate's stability interval WITH the 1-sample delay
#    (margin 5 %, overlaps centred between neighbours), so assumption C2 holds
#    with the delay (worst max|root| 0.988) as well as without it (0.985);
#  - the noisy case's n_d weight is derived from the assumed bound on the unmodeled
#    delay (1 sample): w = θ̄²·G, G = Σ_j g_j² δ0^-(j-1) for the impulse response g of
#    (N_U/Λp)(z⁻¹ − 1), θ̄ = 3.5, so that w·n_d ≥ η_delay² (w = 7.48e-05). Without it the
#    estimate follows the delay's error during every reference step's transient and
#    crosses into the neighbouring subset (β_σ < 0.95) at 30, 60 and 90 s;
#  - the noisy case switches on the sum (14), J_i(t) = Σ (ε_i m_s)², instead of (15),
#    whose running maximum is fixed by the first transient and freezes the switching.
# The ideal case is exactly config/two_cart.yaml's law (n_d weight 0, signal (14)).
/**:
  ros__parameters:
    sample_time: 0.1            # Ts (s)
    plant_model:                # two carts, eq. (20)
      mass: 1.0                 # M (kg)
      friction: 0.0             # b (N s/m)
      omega: [0.04, 3.5]        # Ω, eq. (21) (N/m)
    subsets:                    # Ω_i = [lower_i, upper_i], one per candidate
      lower: [0.04, 0.063, 0.1247, 0.1995, 0.318, 0.583, 1.1062]   # inside the delayed Θ_i
      upper: [0.0697, 0.1401, 0.2646, 0.4123, 0.7336, 1.5929, 3.5]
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
        signal: sum             # switching signal (14) (printed for this case: max_average, (15))
        error_bound_delay: 1    # assumed bound on the unmodeled input delay (samples)
        normalisation: delay_bound  # n_d weight w = θ̄² G from that bound (printed: w = 1)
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
      nd_weight: 0.0            # w in m_s² = 1 + φ² + w n_d (printed: 1); the noisy case derives its own
      filter_pole: 0.85         # Λp = filter_gain (z - filter_pole)^4
      filter_gain: 1.0          # printed: 0.15^-4 = 1975.31
    switching:
      hysteresis: 0.05          # h
      initial_index: 7          # i0 (1-based)
    # estimator.dead_zone (Remark 2) is left at its default 0: no dead zone
    amc:
      initial_estimate: 1.77    # θ(0) of the single estimator (AMC, APPC)
/**/controller:
  ros__parameters:
    appc:                       # χ = D0(θ_t) R_t + N0(θ_t) S_t of candidate t
      target_candidate: 5
      target_theta: 0.5
