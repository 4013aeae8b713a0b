"""
Example 1: first level against second level adaptation
======================================================

The paper's Example 1: an unstable second order plant θ_p = [5, 3], the reference model
θ_m = [−24, −8], and three adaptive identification models around the plant. First level
(indirect MRAC) adapts one model; second level adapts three and estimates their weights α
from the linear relation E(t)ᾱ = −e_N(t). Both start from the same estimate.
"""

import matplotlib.pyplot as plt

import mmac
from mmac.experiments import example1, example1_controllers

controllers = example1_controllers()
first = mmac.simulate(example1(controllers["first level (indirect)"], t_final=30.0))
second = mmac.simulate(example1(controllers["second level, adaptive models"], t_final=30.0))

fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), layout="constrained")
for ax, result, title in zip(axes, (first, second), ("first level", "second level")):
    ax.plot(result.time, result.theta_hat, lw=1.5)
    ax.plot(result.time, result.theta_p, "k--", lw=1)
    ax.set(title=title, xlabel="t (s)")
axes[0].set_ylabel("θ̂ (dashed: θ_p)")

# %%
# The metrics are computed at every step in the Rust core:
for name, result in (("first level", first), ("second level", second)):
    m = result.metrics
    print(f"{name}: parameter convergence time {m.parameter_convergence_time:.3g} s, ISE {m.ise:.3g}")
