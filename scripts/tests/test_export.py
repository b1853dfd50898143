"""The exported TorchScript policy, loaded with torch.jit.load, reproduces the Rust
critic on the probe inputs the exporter recorded, takes any batch size and any angle
range, and refuses inputs of the wrong width -- for every encoding."""
import json
import math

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


def test_angles_in_any_range_give_the_same_q(exported_all):
    for encoding, policy in exported_all.items():
        m = torch.jit.load(str(policy))
        fields = sidecar(policy)["raw_fields"]
        g = torch.Generator().manual_seed(0)
        raw = torch.rand(64, len(fields), generator=g)
        raw[:, 0] = 1000 + raw[:, 0] * 30000
        raw[:, 1:3] = raw[:, 1:3] * 2 * math.pi
        if len(fields) == 5:
            raw[:, 3:] = (raw[:, 3:] - 0.5) * 40000
        base = m(raw)
        for col in (1, 2):
            for shift in (2 * math.pi, -2 * math.pi, -4 * math.pi):
                shifted = raw.clone()
                shifted[:, col] += shift
                torch.testing.assert_close(m(shifted), base, rtol=1e-4, atol=1e-4, msg=f"{encoding} col {col}")
        # psi = -pi/2 straight from atan2 is the heading 3pi/2.
        a, b = raw[:1].clone(), raw[:1].clone()
        a[0, 2], b[0, 2] = -math.pi / 2, 1.5 * math.pi
        torch.testing.assert_close(m(a), m(b), rtol=1e-4, atol=1e-4)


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
    assert side["encoding"] in ("paper", "relative", "area")
    assert side["raw_fields"][:3] == ["d_t_m", "psi_t_rad", "psi_rad"]
    assert len(side["raw_ranges"]) == len(side["raw_fields"])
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
    for policy in [exported]:
        r = subprocess.run([sys.executable, str(root / "scripts" / "fly_policy.py"), str(policy), "--seed", "3"],
                           capture_output=True, text=True, check=True)
        assert "outcome" in r.stdout


def test_example_script_flies_an_area_policy(exported_all):
    import subprocess
    import sys
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, str(root / "scripts" / "fly_policy.py"), str(exported_all["area"]),
                        "--seed", "3"], capture_output=True, text=True, check=True)
    assert "outcome" in r.stdout
