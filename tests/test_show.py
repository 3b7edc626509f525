"""auvctl show: one compare episode replayed from its seed, checked against its row."""

import json

from conftest import assert_user_error

from auvctl.cli import main


def test_show_replays_an_episode_as_its_row_says(tmp_path):
    out = tmp_path / "c"
    assert main(["compare", "--methods", "apf", "--scenarios", "high-speed", "--runs", "1",
                 "--condition", "pursuers", "--trajectories", "0", "--no-progress",
                 "--workers", "1", "--out", str(out)]) == 0  # fmt: skip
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


def test_show_refuses_a_bad_output_before_rendering(tmp_path, monkeypatch, capsys):
    """--out x.txt, or an .mp4 without ffmpeg, is refused before anything is replayed."""
    from auvctl.evaluation import show

    out = tmp_path / "c"
    out.mkdir()
    (out / "episodes.csv").write_text("")

    def no_replay(*a, **k):
        raise AssertionError("replayed before checking --out")

    monkeypatch.setattr(show, "replay", no_replay)
    base = ["show", str(out), "--method", "apf", "--scenario", "static", "--run", "0"]
    assert main([*base, "--out", str(tmp_path / "x.txt")]) == 2
    assert "write a .gif or an .mp4" in capsys.readouterr().err
    monkeypatch.setattr(show.shutil, "which", lambda name: None)
    assert main([*base, "--out", str(tmp_path / "x.mp4")]) == 2
    assert "needs ffmpeg" in capsys.readouterr().err


def test_show_prints_progress(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["compare", "--methods", "apf", "--scenarios", "static", "--runs", "1",
                 "--seed", "5", "--trajectories", "0", "--no-progress", "--workers", "1",
                 "--out", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["show", str(out), "--method", "apf", "--scenario", "static", "--run", "0",
                 "--out", str(tmp_path / "ep.gif"), "--every", "5"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "show: 10 frames" in err
