"""Tube-based robust MPC baseline on the shared CasADi model (``auvctl.baselines.rmpc``).

Not implemented yet: see the RMPC issue (build step 4 of 7).
"""
