"""Controllers for harness tests (importable because pytest puts tests/ on sys.path)."""

import numpy as np

from auvctl.control import Controller


class Straight(Controller):
    name = "straight"

    def act(self, obs, info):
        return np.array([0.0, 0.0, 0.0])


class Raising(Controller):
    name = "raising"

    def __init__(self):
        self.k = 0

    def reset(self, seed, world):
        self.k = 0

    def act(self, obs, info):
        self.k += 1
        if self.k > 5:
            raise RuntimeError("solver exploded")
        return np.zeros(3)


class NaNs(Controller):
    name = "nans"

    def act(self, obs, info):
        return np.array([np.nan, 0.0, 0.0])


def make_straight():
    return Straight()


def make_raising():
    return Raising()


def make_nans():
    return NaNs()


class Sleepy(Controller):
    """Hangs in its first decision (a solver that never returns)."""

    name = "sleepy"

    def act(self, obs, info):
        import time

        time.sleep(3600.0)
        return np.zeros(3)


def make_sleepy():
    return Sleepy()
