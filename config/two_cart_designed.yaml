# Made by: scripts/design_bank.py config/two_cart.yaml --margin 0.95 --candidates-max 7 --overlap 0.15 --rate 0.05 --out config/two_cart_designed.yaml
# from config/two_cart.yaml's plant family, Ω = [0.04, 3.5].
# 7 candidates by pole placement at (z - 0.75)^7 at their nominal points (poles tried: 0.85: more than 7 boxes (worst [0.0552, 1.348], max|root| 1.0243); 0.8: more than 7 boxes (worst [0.237, 0.8221], max|root| 0.9861); 0.75: 7 boxes).
# Certified margins (edge theorem: every root of every loop on Ω_i in |z| <= ρ_i, input delays 0 samples): 0.9449, 0.9487, 0.9478, 0.9490, 0.9493, 0.9496, 0.9499.
# i0 = 6: the smallest worst max|root| over Ω (1.0357); AMC's θ(0) and APPC's target at C6's nominal point.
# Γ_jj = 0.05 / (mean square of φ_j over a reference period, geometric mean over the candidates).
# Monte Carlo θ*: Ω's corners (physical ones) and the centres of the overlaps. See docs/bank_design.md.
# Not certified: the noisy case has an input delay of 1 sample, which this bank is not certified for (design with --delay 1; verify_bank.py --delay 1 checks it).
/**:
  ros__parameters:
    sample_time: 0.1
    plant_model:
      mass: 1.0
      friction: 0.0
      omega: [0.04, 3.5]
    subsets:
      lower: [0.04, 0.07411, 0.1415, 0.2666, 0.5125, 0.9637, 1.763]
      upper: [0.08245, 0.145, 0.2732, 0.5255, 1.02, 1.89, 3.5]
    bank:
      design: pole_placement
      nominal: [0.04985, 0.09407, 0.1788, 0.3393, 0.6545, 1.236, 2.278]
      pole: 0.75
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
      theta: 0.05
      case: ideal
      seed: 0
      duration: 100.0
    monte_carlo:
      thetas: [0.04, 3.5, 0.07817, 0.1432, 0.2699, 0.519, 0.9915, 1.825]
/**/plant:
  ros__parameters:
    initial_state_range: 0.5
/**/supervisor:
  ros__parameters:
    estimator:
      gain: 0.6054
      delta0: 0.99
      nd_weight: 0.0
      filter_pole: 0.85
      filter_gain: 1.0
    switching:
      hysteresis: 0.05
      initial_index: 6
    amc:
      initial_estimate: 1.236
    multi_amc:
      initial_estimates: [0.04985, 0.09407, 0.1788, 0.3393, 0.6545, 1.236, 2.278]
/**/controller:
  ros__parameters:
    appc:
      target_candidate: 6
      target_theta: 1.236
