# A plant without an integrator, for scripts/design_bank.py: a mass on a spring with damping,
#   m·ÿ + b·ẏ + k·y = u,   m = 2 kg, b = 0.4 N s/m, the stiffness unknown: θ = k/m in [0.5, 20] 1/s².
# Euler at Ts = 0.05 s: D0(z, θ) = (z - 1)² + (b/m)·Ts·(z - 1) + θ·Ts² = z² - 1.99 z + 0.99 + 0.0025 θ,
# N0 = Ts²/m = 0.00125 (y in m, u in N). D0(1, θ) = 0.0025 θ ≠ 0: no pole at z = 1, so the designer puts the
# integrator z/(z - 1) into the controller (bank.integrator: true).
#   .venv/bin/python scripts/design_bank.py docs/examples/mass_spring_plant.yaml --delay 1 --out config/mass_spring.yaml
/**:
  ros__parameters:
    sample_time: 0.05
    plant_model:
      model: affine_tf
      parameters: {names: [k/m], units: ["1/s²"]}
      denominator: {d0: [1.0, -1.99, 0.99], d1: [0.0025]}
      numerator: {n0: [0.00125], n1: [0.0]}
      omega: {lower: [0.5], upper: [20.0]}
      output_unit: m
