"""auvctl show: one compare episode replayed from its seed, checked against its row."""

import json

from conftest import assert_user_error

from auvctl.cli import main


def test_show_replays_an_episode_as_its_row_says(tmp_path):
    out = tmp_path / "c"
    assert main(["compare", "--methods", "apf", "--scenarios", "high-speed", "--runs", "1",
                 "--condition", "pursuers", "--trajectories", "0", "--no-progress",
                 "--out", str(out)]) == 0  # fmt: skip
    gif = tmp_path / "ep.gif"
    assert main(["show", str(out), "--method", "apf", "--scenario", "high-speed", "--run", "0",
                 "--out", str(gif), "--every", "20"]) == 0  # fmt: skip
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    base = ["show", str(out), "--method", "apf", "--scenario", "high-speed", "--out", str(gif)]
    assert_user_error([*base, "--run", "7"], tmp_path, match="has no episode")
    meta = json.loads((out / "run.json").read_text())
    meta["condition"] = "dense"  # not the world the row was played in
    (out / "run.json").write_text(json.dumps(meta))
    assert_user_error([*base, "--run", "0"], tmp_path, match="cannot replay")
