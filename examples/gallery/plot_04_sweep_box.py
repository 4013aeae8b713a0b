"""
A sweep over a box of plants
============================

200 plants drawn by Latin hypercube from Example 1's box [0, 10] × [0, 6], each run with first
and second level adaptation on the Rust batch engine (all cores, SIMD lanes). The empirical
distributions show how often, and how fast, each method's estimate converges.
"""

import mmac
from mmac import sampling
from mmac.experiments import example1, example1_controllers

plants = sampling.latin_hypercube([0.0, 0.0], [10.0, 6.0], runs=200, seed=1)
methods = {
    name: example1(controller, t_final=30.0)
    for name, controller in example1_controllers().items()
    if name != "second level, fixed models"
}
comparison = mmac.compare(methods, theta_p=plants, progress=False)
comparison.plot()

# %%
# One table of every run, and the quantiles per method:
table = comparison.to_pandas()
print(table.groupby("method")["parameter_convergence_time"].describe())
