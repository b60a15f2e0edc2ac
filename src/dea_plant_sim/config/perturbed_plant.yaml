# A plant that is not Table 1: twelve parameters of eq. (15) moved by 2-33 %, and
# a noisy sensor (1 um standard deviation before the 16-bit quantisation). The README's
# "Reproducing the paper" records open-loop runs of it and identifies it back from the bags
# (`identify --truth` this file).
plant_sim:
  ros__parameters:
    m: 1.3
    k: 38.0
    eta0: 0.15
    k1: 500.0
    k2: 150.0
    k3: 3.5
    k4: 0.2
    eta1: 0.08
    eta2: 0.3
    eta3: 4.0
    eta4: 15.0
    b: 0.009
    c: 0.17
    d: 0.55
    sensor_noise_std: 1.0e-6
    sensor_seed: 3
