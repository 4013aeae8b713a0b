"""
A sweep on a Dask cluster
=========================

``executor=`` takes any ``concurrent.futures`` executor; a Dask client's ships the chunks
of runs as plain data to its workers. Here the cluster is local (a scheduler and two workers
in this process); a real one is ``Client("tcp://scheduler:8786")``. The results are those of
the local run, bit for bit.
"""

import numpy as np
from distributed import Client, LocalCluster

import mmac
from mmac import sampling
from mmac.experiments import example1, example1_controllers

base = example1(example1_controllers()["second level, adaptive models"], t_final=10.0)
plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=64, seed=3)

options = dict(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None, silence_logs=50)
with LocalCluster(**options) as cluster:
    with Client(cluster) as client:
        on_cluster = mmac.sweep(base, theta_p=plants, executor=client.get_executor(), progress=False)
local = mmac.sweep(base, theta_p=plants, progress=False)
print("identical to the local run:", np.array_equal(on_cluster.ise, local.ise))
on_cluster.plot()
