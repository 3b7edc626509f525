import dataclasses
import math

import numpy as np
import pytest
import torch

from auvctl.env.config import make_config
from auvctl.hdao.config import METHOD_CONFIGS, SMOOTH, TrainConfig
from auvctl.hdao.hierarchy import (
    AVOID,
    BOTH,
    NAVIGATE,
    HierState,
    low_level_reward,
    remaining_subgoal,
    right_mode,
    smdp_gae,
    subgoal_context,
)
from auvctl.hdao.networks import GaussianActor, HighLevelActor
from auvctl.hdao.policy import HDAOController
from auvctl.hdao.trainer import Trainer

TRIVIAL = {
    "obstacles": {"count": (0, 0)},
    "start_goal_distance": (20.0, 25.0),
    "time_limit": 40.0,
    "current": "none",
}


def test_smdp_gae_matches_a_hand_computed_case():
    g, lam = 0.9, 0.5
    # three macro steps of 2, 3 and 1 steps; the third ends the episode (terminal)
    rewards = np.array([1.0, 2.0, 3.0])
    values = np.array([0.5, 0.4, 0.2])
    next_values = np.array([0.4, 0.2, 9.9])  # 9.9 must be ignored (terminal)
    disc = np.array([g**2, g**3, g**1])
    terminal = np.array([0.0, 0.0, 1.0])
    chain = np.array([1.0, 1.0, 0.0])
    adv, ret = smdp_gae(rewards, values, next_values, disc, terminal, chain, lam)
    d2 = 3.0 - 0.2
    d1 = 2.0 + g**3 * 0.2 - 0.4
    d0 = 1.0 + g**2 * 0.4 - 0.5
    a2 = d2
    a1 = d1 + lam * g**3 * a2
    a0 = d0 + lam * g**2 * a1
    assert np.allclose(adv, [a0, a1, a2])
    assert np.allclose(ret, adv + values)


def test_smdp_gae_does_not_leak_across_a_truncation():
    adv, _ = smdp_gae(
        np.array([1.0, 100.0]),
        np.zeros(2),
        np.array([2.0, 0.0]),
        np.array([0.5, 0.5]),
        np.zeros(2),
        np.array([0.0, 0.0]),  # truncated after the first: bootstrap, no chaining
        0.95,
    )
    assert adv[0] == pytest.approx(1.0 + 0.5 * 2.0)


def test_subgoal_transition_and_body_frame_context():
    s, g = np.array([[10.0, 5.0, 20.0]]), np.array([[3.0, -1.0, 2.0]])
    target = s + g
    s_next = np.array([[11.0, 5.5, 21.0]])
    assert np.allclose(remaining_subgoal(target, s_next), s + g - s_next)
    # heading east (psi = 90 deg): north offset is to the left (negative right)
    ctx = subgoal_context(
        np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 3)), np.array([math.pi / 2]), np.ones(3)
    )
    assert np.allclose(ctx, [[0.0, -1.0, 0.0]], atol=1e-12)


def test_right_mode_and_mode_weights():
    assert list(right_mode(np.array([0.0, 0.1, 0.9]), 0.05, 0.3)) == [NAVIGATE, BOTH, AVOID]
    terms = {k: np.ones(3) for k in ("goal", "progress", "avoid", "terminal")}
    r = low_level_reward(
        terms, np.array([NAVIGATE, AVOID, BOTH]), np.zeros(3), np.zeros(3), 0.1, 0.1
    )
    assert list(r) == [3.0, 2.0, 4.0]  # nav = goal + progress; avoid; both; + terminal


def test_entropy_depends_on_the_state():
    torch.manual_seed(0)
    actor = GaussianActor(8, 3, (16,), (-5.0, 0.0))
    torch.nn.init.normal_(actor.log_std.weight, std=0.5)
    high = HighLevelActor(8, 3, 3, (16,), (-5.0, 0.0))
    torch.nn.init.normal_(high.mode.weight, std=0.5)
    obs = torch.randn(2, 8)
    with torch.no_grad():
        _, log_std = actor(obs)
        ent = GaussianActor.entropy(log_std)
        _, _, logits = high(obs)
        hm = HighLevelActor.mode_entropy(logits)
    assert abs(float(ent[0] - ent[1])) > 1e-3
    assert abs(float(hm[0] - hm[1])) > 1e-4


@pytest.mark.parametrize("method", ["hdao", "hdao-co", "hdao-dcpa", "hdao-tcpa", "ppo"])
def test_variants_build_from_configuration(method):
    cfg = METHOD_CONFIGS[method]
    env = make_config("static", **cfg.env)
    expected = {"hdao": "cti", "hdao-co": "distance", "hdao-dcpa": "dcpa", "hdao-tcpa": "tcpa"}
    assert env.risk == expected.get(method, "cti")
    assert env.observation.risk_in_obs is (method != "hdao-co")
    assert cfg.hierarchical is (method != "ppo")
    # the variants differ from hdao only in their environment (and name)
    if method.startswith("hdao"):
        assert dataclasses.replace(cfg, env={}, method="hdao") == METHOD_CONFIGS["hdao"]
    # every method of the family gets the same smoothness regularisation
    caps = {"caps_temporal": cfg.caps_temporal, "caps_spatial": cfg.caps_spatial}
    assert caps == SMOOTH and min(caps.values()) > 0


def test_hdao_paper_is_hdao_without_the_smoothness_term():
    paper, hdao = METHOD_CONFIGS["hdao-paper"], METHOD_CONFIGS["hdao"]
    assert (paper.caps_temporal, paper.caps_spatial) == (0.0, 0.0)
    unsmoothed = dataclasses.replace(hdao, method="hdao-paper", caps_temporal=0.0, caps_spatial=0.0)
    assert paper == unsmoothed


def test_hdao_dr_is_hdao_trained_on_randomised_episodes():
    from auvctl.hdao.config import DOMAIN_RANDOMISATION, training_scenario
    from auvctl.world.scenarios import get_scenario

    dr, hdao = METHOD_CONFIGS["hdao-dr"], METHOD_CONFIGS["hdao"]
    assert dataclasses.replace(dr, method="hdao", randomise={}) == hdao
    sc = training_scenario(dr, "high-speed")  # what its training episodes are
    assert sc.mismatch.level == 0.2 and sc.sonar.mode == "sonar"
    assert sc.faults.thrust_scale == (0.6, 1.0) and sc.current_knowledge.mode == "estimate"
    assert training_scenario(hdao, "high-speed") == get_scenario("high-speed")
    assert DOMAIN_RANDOMISATION is dr.randomise


def _small_hdao(**kw):
    base = TrainConfig(
        scenarios=("low-speed",),
        envs_per_scenario=2,
        rollout=128,
        batch_size=32,
        epochs=2,
        eval_every=2,
        eval_episodes=2,
        checkpoint_every=2,
        total_steps=512,
        hierarchical=True,
        curiosity=0.01,
        action_repeat=2,
        macro_steps=4,
        subgoal_lead=3.0,
    )
    return dataclasses.replace(base, **kw)


def test_hierarchical_resume_equals_an_uninterrupted_run(tmp_path):
    cfg = _small_hdao()
    a = Trainer(cfg, tmp_path / "a", log=lambda m: None)
    a.train()
    b = Trainer(cfg, tmp_path / "b", log=lambda m: None)
    b.train(total_steps=256)
    c = Trainer(cfg, tmp_path / "b", log=lambda m: None)
    c.load()
    c.train()
    for mod_a, mod_c in (
        (a.agent.actor, c.agent.actor),
        (a.agent.actor_h, c.agent.actor_h),
        (a.agent.critic_h, c.agent.critic_h),
    ):
        for (ka, va), (kc, vc) in zip(
            mod_a.state_dict().items(), mod_c.state_dict().items(), strict=True
        ):
            assert ka == kc and torch.equal(va, vc), ka


def test_high_level_batch_is_smdp(tmp_path):
    tr = Trainer(_small_hdao(), tmp_path / "h", log=lambda m: None)
    batch = tr.collect()
    high = batch["high"]
    n_env_decisions = tr.cfg.steps_per_env * tr.cfg.n_envs
    # at least one macro step per macro_steps decisions of each environment
    assert len(high["obs"]) >= n_env_decisions // tr.cfg.macro_steps
    assert set(np.unique(high["mode"])) <= {0, 1, 2}
    assert np.all(np.isfinite(high["adv"]))


def test_hdao_controller_reproduces_the_trainer(tmp_path):
    tr = Trainer(_small_hdao(total_steps=256), tmp_path / "p", log=lambda m: None)
    tr.train()
    ctrl = HDAOController(tmp_path / "p" / "policy")
    core = tr.eval_cores[0]
    core.reset_env(0, 123)
    core.reset_env(1, 124)
    core.refresh()
    state = HierState.new(core.n)
    ctrl.reset(0, {})
    plain = HDAOController(tmp_path / "p" / "policy")  # the numpy path of the same decision
    plain.low._kernel = plain.high._kernel = False
    plain.reset(0, {})
    for _ in range(30):
        a = tr.agent.act_deterministic(core.observe(), core.sim.x, core.goal, state)
        obs, world = core.observe()[0], core.world_state(0)
        b = ctrl.decide(obs, world)
        assert np.allclose(np.clip(a[0], -1, 1), b, atol=1e-5)
        assert np.allclose(plain.decide(obs, world), b, atol=1e-5)
        assert (plain.mode, plain._macro) == (ctrl.mode, ctrl._macro)
        core.step(a)
        over, _ = tr.agent.advance(state, core.sim.x[:, :3])
        state.need |= over


@pytest.mark.long
def test_a_short_hierarchical_training_improves_on_an_easy_task(tmp_path):
    cfg = TrainConfig(
        scenarios=("static",),
        envs_per_scenario=8,
        rollout=512,
        batch_size=64,
        total_steps=40_000,
        eval_every=100,
        eval_episodes=8,
        checkpoint_every=100,
        env=TRIVIAL,
        hierarchical=True,
        action_repeat=5,
        lr_actor=3e-4,
        lr_critic=3e-4,
        lr_high_actor=3e-4,
        lr_high_critic=3e-4,
        subgoal_scale=(8.0, 8.0, 3.0),
        subgoal_reached=1.0,
    )
    tr = Trainer(cfg, tmp_path / "t", log=lambda m: None)
    before = tr.evaluate()[0]["mean_return"]
    tr.train()
    after = tr.evaluate()[0]["mean_return"]
    assert after > before + 5.0, (before, after)


def test_domain_randomisation_changes_the_training_episodes_only(tmp_path):
    cfg = _small_hdao(
        randomise={"mismatch": {"level": 0.2}, "faults": {"thrust_scale": [0.6, 1.0]}}
    )
    tr = Trainer(cfg, tmp_path / "dr", log=lambda m: None)
    sc = tr.cores[0].config.scenario
    assert sc.mismatch.level == 0.2 and sc.faults.thrust_scale == (0.6, 1.0)
    assert tr.cores[0].sim.plant is not None
    ev = tr.eval_cores[0].config.scenario  # train-eval episodes stay nominal
    assert not ev.mismatch.active and not ev.faults.active
    tr.train()
    assert (tmp_path / "dr" / "policy.json").exists()
    with pytest.raises(ValueError, match=r"between 0 and 0\.9"):
        _small_hdao(randomise={"mismatch": {"level": 3.0}})
    with pytest.raises(TypeError):
        _small_hdao(randomise={"weather": "stormy"})
