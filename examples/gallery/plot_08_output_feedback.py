"""
Input and output only: first versus second level
================================================

Two unstable plants of which only u and y are measured — relative degree 1,
``2(s + 3)/(s² − s + 2)``, and relative degree 2, ``1/(s² − 2s + 3)`` — identified and
controlled at once. Second level weighs a fixed bank of N = n + m + 2 transfer functions;
first level adapts one model from the bank's centroid. Each at the best of three gains.
"""

import matplotlib.pyplot as plt
import numpy as np

from mmac.experiments.output_feedback import output_comparison, output_table

runs = output_comparison()
fig, axes = plt.subplots(2, 2, figsize=(8, 5.5), sharex=True, layout="constrained")
for row, plant in enumerate(("relative degree 1", "relative degree 2")):
    for run in (r for r in runs if r.plant == plant):
        result = run.result
        style = "-" if run.level.startswith("second") else "--"
        output_error = np.abs(result.output_error)
        coefficient_error = np.linalg.norm(result.coefficient_error, axis=1)
        axes[row, 0].semilogy(result.time, np.maximum(output_error, 1e-16), style, lw=1.2, label=run.level)
        axes[row, 1].semilogy(result.time, coefficient_error, style, lw=1.2, label=run.level)
    axes[row, 0].set(ylabel=f"|y − y_m|, {plant}")
    axes[row, 1].set(ylabel="‖ĉ − c_p‖")
axes[0, 0].legend(fontsize=7)
for ax in axes[1]:
    ax.set_xlabel("t (s)")
print(output_table(runs))
