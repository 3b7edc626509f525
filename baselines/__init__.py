"""Baseline controllers compared with HDAO (installed as ``auvctl.baselines``)."""
