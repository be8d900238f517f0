"""The IEEE 39-bus emergency load-shedding application (EXARL-PARS paper §3.2).

``env`` the FIDVR environment (batched pool and Gymnasium env), ``scenarios`` the fault sets
it trains and is tested on, ``baselines`` what a utility would run without RL, ``evaluation``
the per-case table that puts a policy and the baselines side by side, ``figures`` the paper's
Figure 3b.
"""
