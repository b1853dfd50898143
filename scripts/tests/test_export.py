"""The exported TorchScript policy, loaded with torch.jit.load, reproduces the Rust
critic on the probe inputs the exporter recorded, takes any batch size, and refuses
inputs that are not [B, 3]."""
import json

import pytest
import torch


def sidecar(policy):
    return json.loads(policy.with_suffix(".json").read_text())


def test_matches_rust_critic(exported):
    m = torch.jit.load(str(exported))
    side = sidecar(exported)
    raw = torch.tensor(side["probe"]["raw"], dtype=torch.float32)
    want = torch.tensor(side["probe"]["q"], dtype=torch.float32)
    got = m(raw)
    assert got.shape == want.shape == (16, len(side["actions"]))
    torch.testing.assert_close(got, want, rtol=1e-6, atol=1e-5)


def test_batch_of_one_and_thousand(exported):
    m = torch.jit.load(str(exported))
    n_actions = len(sidecar(exported)["actions"])
    one = torch.tensor([[5000.0, 1.0, 2.0]])
    assert m(one).shape == (1, n_actions)
    many = torch.rand(1000, 3) * torch.tensor([30000.0, 6.28, 6.28])
    q = m(many)
    assert q.shape == (1000, n_actions)
    torch.testing.assert_close(q[:1], m(many[:1]))
    assert m(many.double()).dtype == torch.float32, "float64 input is cast"


def test_wrong_shape_is_a_clear_error(exported):
    m = torch.jit.load(str(exported))
    with pytest.raises(RuntimeError, match="split_with_sizes"):
        m(torch.zeros(4, 4))
    with pytest.raises(RuntimeError):
        m(torch.zeros(3))


def test_sidecar_describes_the_policy(exported):
    side = sidecar(exported)
    assert side["format"] == "uavroute-policy"
    assert side["actions"] == ["level", "right", "left", "slight_right", "slight_left"]
    assert side["encoding"] in ("paper", "relative")
    assert len(side["maneuvers"]) == 5 and len(side["config_hash"]) == 16


def test_state_dict_of_checkpoint_opens_in_python(run_dir):
    # libtorch's archive cannot hold '.' in names: tch writes them as '|'.
    sd = torch.jit.load(str(run_dir / "best.pt")).state_dict()
    assert sd["online|l0|weight"].shape[1] == 3, "torch Linear layout [out, in]"
    assert "meta" in sd


def test_example_script_flies_an_episode(exported):
    import subprocess
    import sys
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, str(root / "scripts" / "fly_policy.py"), str(exported), "--seed", "3"],
                       capture_output=True, text=True, check=True)
    assert "outcome" in r.stdout
