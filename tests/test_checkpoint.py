import json
import random

import numpy as np
import pytest
import torch

from auvctl.training import (
    CheckpointError,
    flatten_state,
    load_checkpoint,
    save_checkpoint,
    unflatten_state,
)


def _model():
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 2))


def test_round_trip_of_a_network_its_optimiser_and_rng_states(tmp_path):
    net = _model()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.randn(5, 4)).sum().backward()
    opt.step()
    tensors = {f"policy.{k}": v for k, v in net.state_dict().items()}
    skel = flatten_state(opt.state_dict(), "optim", tensors)
    rng = np.random.default_rng(3)
    rng.random()
    meta = {
        "optimiser": skel,
        "numpy_rng": rng.bit_generator.state,
        "python_rng": flatten_state(random.getstate(), "py", {}),
        "steps": 1234,
    }
    torch_state = torch.get_rng_state().clone()
    tensors["torch_rng"] = torch_state
    save_checkpoint(tmp_path / "ck", tensors, meta)
    t, side = load_checkpoint(tmp_path / "ck")
    net2 = _model()
    with torch.no_grad():
        for p in net2.parameters():
            p.add_(1.0)
    net2.load_state_dict(
        {k[7:]: torch.from_numpy(v) for k, v in t.items() if k.startswith("policy.")}
    )
    x = torch.randn(3, 4)
    assert torch.equal(net(x), net2(x))
    opt2 = torch.optim.Adam(net2.parameters(), lr=1e-3)
    opt2.load_state_dict(unflatten_state(side["meta"]["optimiser"], t, as_torch=True))
    assert opt2.state_dict()["param_groups"] == opt.state_dict()["param_groups"]
    r2 = np.random.default_rng()
    r2.bit_generator.state = side["meta"]["numpy_rng"]
    assert r2.random() == rng.random()
    assert side["meta"]["steps"] == 1234 and side["versions"]["torch"] == torch.__version__
    assert np.array_equal(t["torch_rng"], torch_state.numpy())
    torch.set_rng_state(torch.from_numpy(t["torch_rng"]))
    a = torch.rand(3)
    torch.set_rng_state(torch_state)
    assert torch.equal(a, torch.rand(3))


def test_tampered_tensors_are_rejected(tmp_path):
    save_checkpoint(tmp_path / "ck", {"w": np.ones(3)}, {})
    st = tmp_path / "ck.safetensors"
    data = bytearray(st.read_bytes())
    data[-1] ^= 0xFF
    st.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="modified or corrupted"):
        load_checkpoint(tmp_path / "ck")


def test_a_pickle_in_place_of_the_tensors_never_runs(tmp_path):
    import pickle

    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    save_checkpoint(tmp_path / "ck", {"w": np.ones(3)}, {})
    st = tmp_path / "ck.safetensors"
    st.write_bytes(pickle.dumps(Evil()))
    side = json.loads((tmp_path / "ck.json").read_text())
    side["tensors_sha256"] = __import__("hashlib").sha256(st.read_bytes()).hexdigest()
    (tmp_path / "ck.json").write_text(json.dumps(side))
    with pytest.raises(CheckpointError, match="cannot be read as safetensors"):
        load_checkpoint(tmp_path / "ck")
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["missing", "not-json", "wrong-format"])
def test_broken_sidecars_are_rejected(tmp_path, damage):
    save_checkpoint(tmp_path / "ck", {"w": np.ones(3)}, {})
    js = tmp_path / "ck.json"
    if damage == "missing":
        js.unlink()
        match = "incomplete"
    elif damage == "not-json":
        js.write_text("{nope")
        match = "not valid JSON"
    else:
        js.write_text(json.dumps({"format": "sb3-zip"}))
        match = "not an auvctl checkpoint"
    with pytest.raises(CheckpointError, match=match):
        load_checkpoint(tmp_path / "ck")
