"""C-APF-TD3 baseline: potential-field-guided TD3 (``auvctl.baselines.capf_td3``).

Not implemented yet: see the training issue (build step 5 of 7).
"""
