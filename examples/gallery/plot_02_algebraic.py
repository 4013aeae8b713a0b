"""
The algebraic estimate of α
===========================

With fixed models, E(t)ᾱ = −e_N(t) holds at every instant once the models' errors have
developed, so one least-squares solve gives α* at once (Figure 1 of the paper). Here the
estimate is taken at t = 0.5 s and held; the differential law is shown beside it.
"""

import matplotlib.pyplot as plt

import mmac
from mmac import signals as sig
from mmac.experiments import ALGEBRAIC_MODELS, ALGEBRAIC_THETA_M, ALGEBRAIC_THETA_P

base = mmac.Scenario(
    plant=mmac.Plant(theta=ALGEBRAIC_THETA_P, x0=[1.0, 0.0]),
    reference=mmac.ReferenceModel(theta=ALGEBRAIC_THETA_M),
    controller=mmac.SecondLevel(models=ALGEBRAIC_MODELS, estimator=mmac.Algebraic(at=[0.5])),
    reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
    t_final=3.0,
)
algebraic = mmac.simulate(base)
differential = mmac.simulate(
    base.replace(controller=mmac.SecondLevel(models=ALGEBRAIC_MODELS, alpha_gain=5.0))
)

fig, ax = plt.subplots(figsize=(6, 3.4), layout="constrained")
ax.plot(algebraic.time, algebraic.alpha, lw=1.8, label=[f"α_{i + 1}, algebraic" for i in range(3)])
labels = [f"α_{i + 1}, differential" for i in range(3)]
ax.plot(differential.time, differential.alpha, ":", lw=1.4, label=labels)
ax.set(xlabel="t (s)", ylabel="α")
ax.legend(fontsize=7, ncol=2)
print(algebraic.log[0])
