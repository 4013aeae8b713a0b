"""
The α law with memory after a short excitation
==============================================

Two pulses of r in the first 2 s, then nothing: the models' errors die out with the transient,
and with them E. The differential law stops where it was; :class:`mmac.Forgetting` keeps
integrating ``ᾱ̇ = −γ_α (M ᾱ + v)`` with the memory ``M = ∫ e^(−σ(t−s)) EᵀE ds`` and reaches α*.
"""

import matplotlib.pyplot as plt
import numpy as np

from mmac import placement
from mmac.experiments import EXAMPLE1_MODELS, EXAMPLE1_THETA_P, forgetting_comparison, forgetting_table

runs = [run for run in forgetting_comparison(sigmas=(0.01,)) if run.excitation == "window"]
alpha_star = placement.barycentric(EXAMPLE1_MODELS, EXAMPLE1_THETA_P)

fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), sharex=True, layout="constrained")
for run, style in zip(runs, ("--", "-")):
    result = run.result
    top.plot(
        result.time, result.alpha, style, lw=1.5, label=[f"α_{i + 1}, {run.estimator}" for i in range(3)]
    )
    bottom.semilogy(result.time, np.abs(result.alpha - alpha_star).max(axis=1), style, label=run.estimator)
time = runs[0].result.time
top.plot(time, runs[0].result.scenario.reference_input(time) / 100, "k:", lw=1, label="r / 100")
top.set(ylabel="α")
top.legend(fontsize=7, ncol=2)
bottom.set(xlabel="t (s)", ylabel="max |α − α*|")
bottom.legend(fontsize=8)
print(forgetting_table(runs))
