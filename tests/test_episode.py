"""The per-episode loop every per-episode user shares (auvctl.env.episode)."""

from __future__ import annotations

import numpy as np
import pytest

from auvctl.env.episode import play_episode
from auvctl.env.gym_env import AUVAvoidEnv


def _env() -> AUVAvoidEnv:
    return AUVAvoidEnv(scenario="static", obstacles={"count": (0, 0)}, time_limit=3.0)


def test_an_episode_runs_to_its_end_and_counts_steps():
    seen = []
    end = play_episode(_env(), lambda o, i: np.zeros(3), 7, on_step=lambda k, i: seen.append(k))
    assert end.outcome == "timeout" and end.steps == 30 and seen == list(range(1, 31))
    assert len(end.act_ns) == 30 and end.info["outcome"] == "timeout"
    again = play_episode(_env(), lambda o, i: np.zeros(3), 7)
    assert again.ret == end.ret  # the seed fixes the episode


def test_a_failing_controller_is_an_outcome_unless_asked_to_raise():
    def boom(obs, info):
        raise RuntimeError("no")

    end = play_episode(_env(), boom, 1)
    assert end.outcome == "controller_error" and "RuntimeError: no" in end.reason
    end = play_episode(_env(), lambda o, i: np.full(3, np.nan), 1)
    assert end.outcome == "controller_error" and end.steps == 0
    with pytest.raises(RuntimeError):
        play_episode(_env(), boom, 1, catch=False)
