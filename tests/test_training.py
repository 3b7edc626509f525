import dataclasses
import json
import re

import numpy as np
import pytest
import torch

from auvctl.hdao.config import TrainConfig
from auvctl.hdao.policy import PolicyController
from auvctl.hdao.trainer import Trainer

TRIVIAL = {
    "obstacles": {"count": (0, 0)},
    "start_goal_distance": (20.0, 25.0),
    "time_limit": 40.0,
    "current": "none",
}


def _small(**kw):
    base = TrainConfig(
        scenarios=("static", "high-speed"),
        envs_per_scenario=2,
        rollout=256,
        batch_size=64,
        epochs=2,
        eval_every=2,
        eval_episodes=2,
        checkpoint_every=2,
        total_steps=1024,
    )
    return dataclasses.replace(base, **kw)


def test_resume_equals_an_uninterrupted_run(tmp_path):
    cfg = _small()
    a = Trainer(cfg, tmp_path / "a", log=lambda m: None)
    a.train()
    b = Trainer(cfg, tmp_path / "b", log=lambda m: None)
    b.train(total_steps=512)  # stops after 2 updates, with a checkpoint
    with (tmp_path / "b" / "train.csv").open("a") as fh:  # a row written after it
        fh.write("3,768" + ",0" * 9 + "\n")
    c = Trainer(cfg, tmp_path / "b", log=lambda m: None)
    c.load()
    assert ",768," not in (tmp_path / "b" / "train.csv").read_text()  # dropped on resume
    assert c.step == b.step == 512
    c.train()
    for (ka, va), (kc, vc) in zip(
        a.agent.actor.state_dict().items(), c.agent.actor.state_dict().items(), strict=True
    ):
        assert ka == kc and torch.equal(va, vc), ka
    assert (tmp_path / "a" / "train.csv").read_text().splitlines()[-1].split(",")[1] == "1024"
    steps = [ln.split(",")[1] for ln in (tmp_path / "b" / "train.csv").read_text().splitlines()]
    assert steps == [ln.split(",")[1] for ln in (tmp_path / "a" / "train.csv").read_text()
                     .splitlines()]  # fmt: skip


def test_exported_policy_acts_like_the_actor(tmp_path):
    tr = Trainer(_small(total_steps=256), tmp_path / "p", log=lambda m: None)
    tr.train()
    ctrl = PolicyController(tmp_path / "p" / "policy")
    obs = tr.cores[0].observe()[0]
    with torch.no_grad():
        norm = torch.from_numpy(tr.agent.rms.normalise(obs.astype(np.float64)).astype(np.float32))
        ref = tr.agent.actor(norm[None])[0][0].clamp(-1, 1).numpy()
    assert np.allclose(ctrl.act(obs, {}), ref, atol=1e-5)
    assert ctrl.env_overrides == {}


@pytest.mark.long
def test_a_short_training_improves_on_an_easy_task(tmp_path):
    cfg = TrainConfig(
        scenarios=("static",),
        envs_per_scenario=4,
        rollout=512,
        total_steps=12288,
        eval_every=100,
        eval_episodes=8,
        checkpoint_every=100,
        env=TRIVIAL,
    )
    tr = Trainer(cfg, tmp_path / "t", log=lambda m: None)
    before = tr.evaluate()[0]["mean_return"]
    tr.train()
    after = tr.evaluate()[0]["mean_return"]
    assert after > before + 5.0, (before, after)


def test_resume_with_another_configuration_is_refused(tmp_path):
    Trainer(_small(total_steps=256), tmp_path / "r", log=lambda m: None).train()
    other = Trainer(_small(total_steps=256, gamma=0.9), tmp_path / "r", log=lambda m: None)
    with pytest.raises(ValueError, match="another configuration"):
        other.load()


def test_train_cli_errors(tmp_path):
    from conftest import assert_user_error, assert_user_error_here

    assert_user_error(["train", "sac"], tmp_path, match="cannot train 'sac'")  # a real process
    assert_user_error_here(["train", "ppo", "--steps", "0"], tmp_path, match="--steps")
    assert_user_error_here(["train", "ppo", "--scenarios", "deep"], tmp_path,
                           match="unknown scenario")  # fmt: skip
    assert_user_error_here(["train", "capf-td3", "--steps", "0"], tmp_path, match="--steps")
    assert_user_error_here(["train", "hdao", "--set", "nope=1"], tmp_path, match="unknown training")
    assert_user_error_here(["train", "hdao", "--set", "nope"], tmp_path, match="KEY=VALUE")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "checkpoint.json").write_text("{not json")
    assert_user_error_here(["train", "ppo", "--resume", "--out", str(bad)], tmp_path,
                           match="--resume")  # fmt: skip
    assert_user_error_here(["train", "ppo", "--out", str(bad)], tmp_path, match="already holds")


def test_plot_curves_over_seeds(tmp_path):
    from auvctl.cli import main

    dirs = []
    for seed in (0, 1):
        d = tmp_path / f"s{seed}"
        Trainer(_small(total_steps=512, seed=seed), d, log=lambda m: None).train()
        dirs.append(str(d))
    out = tmp_path / "fig5.png"
    assert main(["plot", "curves", *dirs, "--out", str(out)]) == 0
    assert out.stat().st_size > 0 and out.with_suffix(".pdf").exists()
    from conftest import assert_user_error_here

    assert_user_error_here(["plot", "curves", str(tmp_path)], tmp_path,
                           match="not a training folder")  # fmt: skip


def test_ship_picks_by_the_rule_and_copies_curves(tmp_path, monkeypatch):
    import json

    from auvctl.cli import main
    from auvctl.hdao.methods import make_ppo

    dirs = []
    for seed in (0, 1):
        d = tmp_path / f"ppo-seed{seed}"
        Trainer(_small(total_steps=512, seed=seed, method="ppo"), d, log=lambda m: None).train()
        dirs.append(d)
    from auvctl.evaluation import ship

    # the harness's verdict, scripted: seed 1's best_policy is the best candidate
    rates = {("ppo-seed0", "best_policy"): 0.5, ("ppo-seed0", "policy"): 0.6,
             ("ppo-seed1", "best_policy"): 0.9, ("ppo-seed1", "policy"): 0.9}  # fmt: skip
    monkeypatch.setattr(
        ship, "reevaluate",
        lambda m, p, scs, n, w: dict.fromkeys(scs, rates[(p.parent.name, p.name)]),
    )  # fmt: skip
    models = tmp_path / "models"
    assert main(["ship", "ppo", *map(str, dirs), "--models", str(models)]) == 0
    sel = json.loads((models / "ppo" / "selection.json").read_text())
    assert sel["chosen_seed"] == 1 and len(sel["candidates"]) == 2
    assert sel["chosen_policy"] == "policy"  # a tie goes to the later policy
    from auvctl import __version__

    assert sel["auvctl_version"] == __version__
    assert re.fullmatch(r"\d{4}\.\d{2}\.\d{2}\n", (models / "VERSION").read_text())
    assert (models / "ppo" / "curves" / "seed0" / "eval.csv").exists()
    assert (models / "ppo" / "policy.safetensors").read_bytes() == (
        dirs[1] / "policy.safetensors"
    ).read_bytes()
    assert make_ppo(weights=models / "ppo" / "policy").name == "ppo"
    # every seed's own choice ships too: seed 0's final policy (0.6 > 0.5)
    assert [(d["seed"], d["policy"]) for d in sel["seeds"]] == [(0, "policy"), (1, "policy")]
    assert (models / "ppo" / "seeds" / "seed0" / "policy.safetensors").read_bytes() == (
        dirs[0] / "policy.safetensors"
    ).read_bytes()
    monkeypatch.setenv("AUVCTL_MODELS", str(models))
    from auvctl.evaluation.registry import resolve, seed_methods

    assert seed_methods() == ["ppo-seed0", "ppo-seed1"]
    assert resolve("ppo-seed1").make().weights_sha256
    from auvctl.commands.models import per_method, summary

    assert per_method(models)[2] == "| ppo | 2 | 60.0, 90.0 | 75.0 | 1, policy, 90.0 |"
    from auvctl.commands.models import weights_version

    assert weights_version(models) == (models / "VERSION").read_text().strip()
    assert weights_version(tmp_path / "nothing") is None
    listed = summary(models)
    assert [r["seed"] for r in listed if r["shipped"]] == [1] and listed[0]["env_steps"] == 512
    from conftest import assert_user_error_here

    assert_user_error_here(["ship", "hdao", str(dirs[0])], tmp_path, match="not 'hdao'")
    assert_user_error_here(["ship", "ppo", str(tmp_path / "nothing")], tmp_path,
                           match="training folder")  # fmt: skip


def test_ship_reevaluates_through_the_harness(tmp_path):
    from auvctl.evaluation.ship import reevaluate

    d = tmp_path / "ppo-seed0"
    # a policy compare can evaluate carries no world settings (auvctl.training.validate)
    Trainer(_small(total_steps=256, method="ppo"), d, log=lambda m: None).train()
    rates = reevaluate("ppo", d / "policy", ["static"], 2, 1)
    assert set(rates) == {"static"} and rates["static"] in (0.0, 0.5, 1.0)


def test_resume_from_a_damaged_checkpoint_is_one_line_and_changes_nothing(tmp_path):
    import json

    from conftest import assert_user_error_here

    from auvctl.cli import main

    d = tmp_path / "run"
    args = ["train", "ppo", "--steps", "1", "--out", str(d), "--set", "rollout=64",
            "--set", "envs_per_scenario=1", "--set", "eval_episodes=1"]  # fmt: skip
    assert main(args) == 0
    ck = d / "checkpoint.json"
    side = json.loads(ck.read_text())
    del side["meta"]["opt_actor"]  # the optimiser state is gone
    ck.write_text(json.dumps(side))
    before = ck.read_bytes()
    assert_user_error_here([*args, "--resume", "--steps", "500"], tmp_path,
                           match="checkpoint.json is incomplete or damaged (KeyError")  # fmt: skip
    assert ck.read_bytes() == before


@pytest.mark.long
def test_train_seeds_runs_each_seed_resumably(tmp_path):
    from conftest import assert_user_error_here

    from auvctl.cli import main

    tiny = ["--steps", "1", "--set", "rollout=64", "--set", "envs_per_scenario=1",
            "--set", "eval_episodes=1", "--scenarios", "static"]  # fmt: skip
    out = tmp_path / "t"
    assert main(["train", "ppo", "--seeds", "0,2", "--out", str(out), *tiny]) == 0
    for s in (0, 2):
        cfg = json.loads((out / f"ppo-seed{s}" / "config.json").read_text())
        assert cfg["seed"] == s and cfg["scenarios"] == ["static"]
        assert (out / f"ppo-seed{s}" / "policy.safetensors").exists()
    assert not (out / "ppo-seed1").exists()
    assert_user_error_here(["train", "ppo", "--seeds", "0-2", "--out", str(out), *tiny], tmp_path,
                           match="pass --resume")  # fmt: skip
    assert main(["train", "ppo", "--seeds", "0-1", "--out", str(out), "--resume", *tiny]) == 0
    assert (out / "ppo-seed1" / "policy.safetensors").exists()
    for bad, why in (("0-x", "expected e.g. 0-4"), ("3-1", "ranges go up"),
                     ("0-1000000000", "at most")):  # fmt: skip
        assert_user_error_here(["train", "ppo", "--seeds", bad], tmp_path, match=why)
    assert_user_error_here(["train", "ppo", "--seeds", "0-1", "--seed", "3"], tmp_path,
                           match="not both")  # fmt: skip
    assert_user_error_here(["train", "ppo", "--seeds", "0-1", "--set", "nope=1"], tmp_path,
                           match="unknown training setting 'nope'")  # fmt: skip
    assert_user_error_here(["train", "ppo", "--workers", "2"], tmp_path, match="go with --seeds")


def test_tensorboard_logging_is_an_option(tmp_path):
    pytest.importorskip("tensorboard")
    from auvctl.cli import main

    d = tmp_path / "tb"
    args = ["train", "ppo", "--steps", "1", "--out", str(d), "--set", "rollout=64", "--set",
            "envs_per_scenario=1", "--set", "eval_episodes=1", "--tensorboard"]  # fmt: skip
    assert main(args) == 0
    assert list((d / "tensorboard").glob("events.out.tfevents.*"))
    assert (d / "train.csv").exists()  # the CSV stays the record


def test_rollout_next_index_stops_at_episode_ends():
    from auvctl.training.buffers import RolloutBuffer

    buf = RolloutBuffer(3, 2, 1, 1)
    z = np.zeros(2)
    for t in range(3):
        end = np.array([t == 0, False])
        buf.add(t, np.zeros((2, 1)), np.zeros((2, 1)), z, z, z, end | (t == 1), end)
    # flat index t * n + i; a macro-step end (t = 1) is no episode end
    assert buf.next_index().tolist() == [-1, 3, 4, 5, -1, -1]


def test_caps_temporal_term_is_the_distance_to_the_next_decision(tmp_path):
    tr = Trainer(_small(total_steps=256, caps_temporal=2.0), tmp_path / "c", log=lambda m: None)
    batch = tr.collect()
    obs, nxt = torch.from_numpy(batch["obs"]), torch.from_numpy(batch["next"])
    mb = torch.arange(len(obs))
    with torch.no_grad():
        mean, log_std = tr.agent.actor(obs)
        got_mean, got_log_std, got = tr._low_forward(obs, nxt, mb)
    ok = nxt >= 0
    assert 0 < ok.sum() < len(obs)
    ref = 2.0 * (mean[ok] - mean[nxt[ok]]).norm(dim=-1).mean()
    assert got > 0 and torch.allclose(got, ref)
    assert torch.allclose(got_mean, mean) and torch.allclose(got_log_std, log_std)
    assert np.isfinite(tr.learn(batch)["policy_loss"])


def test_caps_terms_use_the_minibatchs_first_rows_and_a_perturbed_input(tmp_path, monkeypatch):
    from auvctl.hdao import trainer

    monkeypatch.setattr(trainer, "CAPS_ROWS", 16)
    cfg = _small(total_steps=256, caps_temporal=1.0, caps_spatial=3.0, caps_sigma=0.1)
    tr = Trainer(cfg, tmp_path / "c", log=lambda m: None)
    batch = tr.collect()
    obs, nxt = torch.from_numpy(batch["obs"]), torch.from_numpy(batch["next"])
    ends = torch.nonzero(nxt < 0).flatten()  # decisions without a next one in the rollout
    rest = torch.randperm(len(obs), generator=torch.Generator().manual_seed(3))
    mb = torch.cat([ends[:2], rest[~torch.isin(rest, ends[:2])][:30]])  # shuffled, 2 ends first
    with torch.no_grad():
        torch.manual_seed(7)
        got_mean, _, got = tr._low_forward(obs, nxt, mb)
        assert torch.allclose(got_mean, tr.agent.actor(obs[mb])[0])  # the whole minibatch
        torch.manual_seed(7)
        mb = mb[:16]  # the CAPS terms: its first 16 rows
        x = obs[mb]
        noisy = x + 0.1 * torch.randn_like(x)
        mean = tr.agent.actor(x)[0]
        nx = nxt[mb]
        ok = nx >= 0
        ref = 1.0 * (mean[ok] - tr.agent.actor(obs[nx[ok]])[0]).norm(dim=-1).mean()
        ref = ref + 3.0 * (mean - tr.agent.actor(noisy)[0]).norm(dim=-1).mean()
    assert torch.allclose(got, ref)
    no_caps = Trainer(_small(total_steps=256), tmp_path / "n", log=lambda m: None)
    assert no_caps._low_forward(obs, nxt, mb)[2] == 0
