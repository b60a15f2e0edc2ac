# A plant weaker than Table 1, for the gain search's training set (`tune_gains`): eleven
# parameters of eq. (15) moved by 8-15 %, the actuation coefficients b, c, d down by 10-14 %,
# so that the reference generator's default peak (0.25 mm) needs 96.9 % of the amplifier's
# 4 kV at equilibrium (Table 1: 86.4 %). On it a force bound below the amplifier's force
# shows in the training cost. It is not the held-out perturbed plant (perturbed_plant.yaml).
plant_sim:
  ros__parameters:
    m: 1.5
    k: 35.0
    eta0: 0.12
    k1: 520.0
    k2: 140.0
    k3: 5.0
    k4: 0.162
    eta1: 0.085
    eta2: 0.2
    eta3: 3.448
    eta4: 15.0
    b: 0.0075
    c: 0.17
    d: 0.54
