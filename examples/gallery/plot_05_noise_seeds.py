"""
Measurement noise over seeds
============================

The controller and the identification models see x_p + ν. Twenty seeds of the same noise
level show the spread of the final weight error; a sweep varies only the seed.
"""

import matplotlib.pyplot as plt
import numpy as np

import mmac
from mmac.experiments import example1, example1_controllers

base = example1(example1_controllers()["second level, adaptive models"], t_final=20.0)
fig, ax = plt.subplots(figsize=(6, 3.4), layout="constrained")
for std in (0.01, 0.03, 0.1):
    noisy = base.replace(measurement_noise=mmac.GaussianNoise(std=std, seed=0))
    sweep = mmac.sweep(noisy, seeds=list(range(20)), progress=False)
    errors = np.sort(sweep.final_parameter_error)
    ax.step(errors, np.arange(1, errors.size + 1) / errors.size, where="post", label=f"std {std}")
ax.set(xscale="log", xlabel="final |θ̂ − θ_p|", ylabel="fraction of seeds")
ax.legend()
