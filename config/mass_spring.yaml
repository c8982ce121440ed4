# Made by: scripts/design_bank.py docs/examples/mass_spring_plant.yaml --margin 0.95 --delay 1 --candidates-max 16 --overlap 0.15 --rate 0.05 --out config/mass_spring.yaml
# from docs/examples/mass_spring_plant.yaml's plant family, Ω = [0.5, 20.0].
# 7 candidates by pole placement at (z - 0.8)^5 at their nominal points (poles tried: 0.85: more than 16 boxes (worst [11.61, 20.0], max|root| 0.9842); 0.8: 7 boxes); behind the controller's integrator z/(z - 1), as the plant has no pole at z = 1 at θ = 20.
# Certified margins (edge theorem: every root of every loop on Ω_i in |z| <= ρ_i, input delays 0, 1 samples): 0.9498, 0.9498, 0.9494, 0.9493, 0.9491, 0.9498, 0.9489.
# i0 = 2: the smallest worst max|root| over Ω (0.9820); AMC's θ(0) and APPC's target at C2's nominal point.
# Γ_jj = 0.05 / (mean square of φ_j over a reference period, geometric mean over the candidates).
# Monte Carlo θ*: Ω's corners (physical ones) and the centres of the overlaps. See docs/bank_design.md.
/**:
  ros__parameters:
    sample_time: 0.05
    plant_model:
      model: affine_tf
      parameters:
        names: [k/m]
        units: [1/s²]
      denominator:
        d0: [1.0, -1.99, 0.99]
        d1: [0.0025]
      numerator:
        n0: [0.00125]
        n1: [0.0]
      omega:
        lower: [0.5]
        upper: [20.0]
      output_unit: m
    reference:
      low: 0.0
      high: 1.0
      period: 60.0
    cases:
      ideal:
        noise_variance: 0.0
        noise_clip_sigma: 3.0
        input_delay: 0
        signal: sum
      noisy:
        noise_variance: 0.01
        noise_clip_sigma: 3.0
        input_delay: 1
        signal: max_average
    scenario:
      scheme: multi-amc
      case: ideal
      seed: 0
      duration: 100.0
      theta: 10.47
    subsets:
      lower: [0.5, 3.586, 6.832, 10.22, 13.1, 15.9, 18.19]
      upper: [4.055, 7.375, 10.73, 13.55, 16.46, 18.78, 20.0]
    bank:
      design: pole_placement
      nominal: [1.855, 5.143, 8.558, 11.34, 14.25, 16.95, 18.96]
      pole: 0.8
      integrator: true
    monte_carlo:
      thetas: [0.5, 20.0, 3.813, 7.098, 10.47, 13.32, 16.18, 18.48]
/**/supervisor:
  ros__parameters:
    estimator:
      delta0: 0.99
      nd_weight: 0.0
      filter_pole: 0.85
      filter_gain: 1.0
      gain: 8.318
    switching:
      hysteresis: 0.05
      initial_index: 2
    multi_amc:
      initial_estimates: [1.855, 5.143, 8.558, 11.34, 14.25, 16.95, 18.96]
    amc:
      initial_estimate: 5.143
/**/controller:
  ros__parameters:
    appc:
      target_candidate: 2
      target_theta: 5.143
