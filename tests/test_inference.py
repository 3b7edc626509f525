import time

import numpy as np
import pytest
import torch

from auvctl.training.inference import NumpyMLP, ObservationNormaliser


def _torch_mlp():
    torch.manual_seed(1)
    return torch.nn.Sequential(
        torch.nn.Linear(74, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 128),
        torch.nn.ReLU(),
        torch.nn.Linear(128, 3),
        torch.nn.Tanh(),
    )


def test_numpy_mlp_matches_torch():
    net = _torch_mlp()
    state = {k: v.detach().numpy() for k, v in net.state_dict().items()}
    mlp = NumpyMLP.from_state_dict(state, "", activation="relu", output="tanh")
    x = np.random.default_rng(0).normal(size=(5, 74))
    with torch.no_grad():
        ref = net(torch.from_numpy(x).float()).double().numpy()
    assert mlp.in_features == 74
    assert np.allclose(mlp(x), ref, atol=1e-5)
    assert np.allclose(mlp(x[0]), ref[0], atol=1e-5)


@pytest.mark.parametrize("output", ["identity", "tanh"])
def test_compiled_single_sample_path_matches_numpy(output):
    state = {k: v.detach().numpy() for k, v in _torch_mlp().state_dict().items()}
    mlp = NumpyMLP.from_state_dict(state, "", activation="relu", output=output)
    x = np.random.default_rng(3).normal(size=(20, 74)) * 3
    batch = mlp(x)  # numpy path
    single = np.array([mlp(row) for row in x])  # the compiled kernel where numba is present
    assert np.allclose(single, batch, atol=1e-5)
    assert not np.array_equal(single[0], single[1])


def test_numpy_mlp_rejects_inconsistent_layers():
    with pytest.raises(ValueError, match="do not match"):
        NumpyMLP([np.zeros((4, 3))], [np.zeros(5)])
    with pytest.raises(ValueError, match="unknown activation"):
        NumpyMLP([np.zeros((4, 3))], [np.zeros(4)], activation="gelu")


def test_normaliser():
    n = ObservationNormaliser(mean=np.array([1.0, 2.0]), var=np.array([4.0, 0.0]), clip=5.0)
    out = n(np.array([3.0, 2.0 + 1e-3]))
    assert out[0] == pytest.approx(1.0) and out[1] == 5.0


def test_one_decision_is_fast_enough_to_measure():
    # a benchmark figure, not a timing goal: `auvctl bench` reports it; here only sanity
    net = _torch_mlp()
    mlp = NumpyMLP.from_state_dict({k: v.detach().numpy() for k, v in net.state_dict().items()}, "")
    x = np.zeros(74)
    t0 = time.perf_counter()
    for _ in range(200):
        mlp(x)
    assert (time.perf_counter() - t0) / 200 < 0.01
