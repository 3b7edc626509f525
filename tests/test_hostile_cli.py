"""Command-line values refused in one line (exit 2, nothing written) instead of being
accepted silently or ending in a traceback."""

import pytest
from conftest import assert_user_error


@pytest.mark.parametrize(
    "args,match",
    [
        (["models", "--models", "/nonexistent"], "no such folder"),
        (["bench", "sim", "--set", "x=1"], "--set goes with bench train"),
        (
            [
                "compare",
                "--methods",
                "apf",
                "--scenarios",
                "static",
                "--workers",
                "100000",
                "--out",
                "o",
            ],
            "more than 512",
        ),
        (
            [
                "show",
                "f",
                "--method",
                "apf",
                "--scenario",
                "static",
                "--run",
                "0",
                "--out",
                "x.txt",
            ],
            "write a .gif or an .mp4",
        ),
        (
            [
                "show",
                "f",
                "--method",
                "apf",
                "--scenario",
                "static",
                "--run",
                "0",
                "--out",
                "/proc/x.gif",
            ],
            "cannot write",
        ),
        (["export", "ppo", "--onnx", "/proc/x.onnx"], "cannot write"),
        (["train", "ppo", "--steps", "1", "--out", "/proc/x"], "cannot write"),
    ],
)
def test_bad_values_are_one_line(tmp_path, args, match):
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "episodes.csv").write_text("")
    assert_user_error(args, tmp_path, match)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("setting", ["rollout=-5", "gamma=2.5", "lr_actor=NaN"])
def test_training_settings_out_of_range_are_one_line(tmp_path, setting):
    assert_user_error(["train", "ppo", "--steps", "1", "--set", setting, "--out", "t"], tmp_path,
                      setting.split("=")[0])  # fmt: skip
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("current", ["/dev/zero", "."])
def test_a_current_that_is_not_a_file_is_named_so(tmp_path, current):
    assert_user_error(["compare", "--methods", "apf", "--scenarios", "static", "--current",
                       current, "--out", "o"], tmp_path, "not a regular file")  # fmt: skip
