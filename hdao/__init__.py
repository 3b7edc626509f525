"""HDAO: hierarchical curiosity-driven PPO and its variants (``auvctl.hdao``).

Not implemented yet: see the HDAO issue (build step 6 of 7).
"""
