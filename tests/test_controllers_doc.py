"""The example controller of docs/controllers.md works at its defaults."""

from pathlib import Path

import numpy as np

from auvctl.env.episode import controller_view, play_episode
from auvctl.env.gym_env import AUVAvoidEnv

DOC = Path(__file__).resolve().parents[1] / "docs" / "controllers.md"


def test_the_documented_goal_seeker_reaches_the_goal():
    text = DOC.read_text()
    code = text[text.index("```python\n# my_auv/controller.py") + 10 :]
    code = code[: code.index("```")]
    ns: dict = {}
    exec(compile(code, "controllers.md", "exec"), ns)  # the documented code, as a user copies it
    outcomes, saturated = [], []
    for seed in range(5):
        env = AUVAvoidEnv(scenario="static", obstacles={"count": (0, 0)})
        ctrl = ns["make_controller"]()
        acts = []

        def act(obs, info, ctrl=ctrl, acts=acts):
            acts.append(ctrl.act(obs, info))
            return acts[-1]

        def reset(info, ctrl=ctrl, env=env, seed=seed):
            ctrl.reset(seed, {**controller_view(info), "config": env.config})

        outcomes.append(play_episode(env, act, seed, on_reset=reset).outcome)
        saturated.append(np.mean(np.abs(np.array(acts)[:, 2]) > 0.99))
    assert outcomes == ["success"] * 5
    assert np.median(saturated) < 0.2  # the stern plane is not pinned at its stop
