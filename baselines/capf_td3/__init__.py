"""C-APF-TD3 baseline: potential-field-guided TD3 (``auvctl.baselines.capf_td3``).

Built so far: the constrained potential field (:mod:`.guidance`) and the environment the
TD3 layer sees (:mod:`.wrapper`).  The TD3 training and the ``capf-td3`` controller with
shipped weights are the rest of the training issue; until then the method is reported as
unavailable by ``auvctl compare``.
"""
