# Made by: scripts/design_bank.py config/two_cart_mass.yaml --margin 0.95 --candidates-max 16 --overlap 0.15 --rate 0.05 --out config/two_cart_mass.yaml
# from config/two_cart_mass.yaml's plant family, Ω = [0.15, 3] × [0.05, 2].
# 5 candidates by pole placement at (z - 0.7)^7 at their nominal points (poles tried: 0.85: more than 16 boxes (worst [0.6708, 3] × [0.1257, 0.3162], max|root| 0.9896); 0.8: more than 16 boxes (worst [0.15, 3] × [0.7952, 1.261], max|root| 0.9779); 0.75: more than 16 boxes (worst [0.15, 3] × [0.7952, 1.261], max|root| 0.9618); 0.7: 5 boxes).
# Certified margins (edge theorem: every root of every loop on Ω_i in |z| <= ρ_i, input delays 0 samples): 0.9460, 0.9476, 0.9493, 0.9484, 0.9476.
# i0 = 5: the smallest worst max|root| over Ω (1.0418); AMC's θ(0) and APPC's target at C5's nominal point.
# Γ_jj = 0.05 / (mean square of φ_j over a reference period, geometric mean over the candidates).
# Monte Carlo θ*: Ω's corners (physical ones) and the centres of the overlaps. See docs/bank_design.md.
/**:
  ros__parameters:
    sample_time: 0.1
    plant_model:
      model: two_cart_mass
      mass1: 1.0
      stiffness: [0.1, 1.0]
      mass2: [0.5, 2.0]
      omega:
        lower: [0.15, 0.05]
        upper: [3.0, 2.0]
    subsets:
      lower:
        c1: [0.15, 0.05]
        c2: [0.15, 0.1043]
        c3: [0.15, 0.2174]
        c4: [0.15, 0.4641]
        c5: [0.15, 0.9666]
      upper:
        c1: [3.0, 0.1184]
        c2: [3.0, 0.2237]
        c3: [3.0, 0.4775]
        c4: [3.0, 1.007]
        c5: [3.0, 2.0]
    bank:
      design: pole_placement
      nominal:
        c1: [0.428, 0.065]
        c2: [0.428, 0.1368]
        c3: [0.428, 0.2876]
        c4: [0.428, 0.6111]
        c5: [0.428, 1.268]
      pole: 0.7
    verification:
      grid_points: [41, 41]
    monte_carlo:
      thetas:
        t1: [0.15, 0.05]
        t2: [0.3, 0.2]
        t3: [1.5, 0.5]
        t4: [3.0, 2.0]
        t5: [0.6708, 0.1111]
        t6: [0.6708, 0.2205]
        t7: [0.6708, 0.4708]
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
      theta: [0.375, 0.125]
      case: ideal
      seed: 0
      duration: 100.0
/**/plant:
  ros__parameters:
    initial_state_range: 0.5
/**/supervisor:
  ros__parameters:
    estimator:
      gain: [138.6, 0.3073]
      delta0: 0.99
      nd_weight: 0.0
      filter_pole: 0.85
      filter_gain: 1.0
    switching:
      hysteresis: 0.05
      initial_index: 5
    amc:
      initial_estimate: [0.428, 1.268]
    multi_amc:
      initial_estimates:
        c1: [0.428, 0.065]
        c2: [0.428, 0.1368]
        c3: [0.428, 0.2876]
        c4: [0.428, 0.6111]
        c5: [0.428, 1.268]
/**/controller:
  ros__parameters:
    appc:
      target_candidate: 5
      target_theta: [0.428, 1.268]
