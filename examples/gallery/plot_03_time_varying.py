"""
A time-varying plant
====================

The paper's third order plant whose parameters vary sinusoidally, with four fixed models at
the vertices of a simplex around their range: second level follows θ_p(t) as α(t).
"""

import matplotlib.pyplot as plt

import mmac
from mmac.experiments import time_varying_scenario, varying_models, varying_plant_theta

controller = mmac.SecondLevel(models=varying_models(), alpha_gain=200.0)
result = mmac.simulate(time_varying_scenario(varying_plant_theta(), controller, t_final=40.0))
fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, layout="constrained")
axes[0].plot(result.time, result.theta_p, "k--", lw=1)
axes[0].plot(result.time, result.theta_hat, lw=1.3)
axes[0].set_ylabel("θ_p (dashed), θ̂")
axes[1].plot(result.time, result.alpha, lw=1.3)
axes[1].set(xlabel="t (s)", ylabel="α")
print(result.metrics)
