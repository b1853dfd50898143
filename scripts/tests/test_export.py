"""The exported TorchScript policy, loaded with torch.jit.load, reproduces the Rust
critic on the probe inputs the exporter recorded, takes any batch size and any angle
range, and refuses inputs of the wrong width -- for every encoding."""
import json
import math
import pathlib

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


@pytest.mark.parametrize("policy", ["models/f16/members/seed1.pt", "models/route_zones/policy.pt",
                                    "models/f16/policy.pt"])
def test_example_script_flies_any_export_in_the_modules_env(policy):
    """scripts/fly_policy.py flies roll and zone policies (their bank, roll rate, waypoint
    and zone fields) and a policy behind the safety filter in uavroute's own env with the
    sidecar's config: its episodes are the env's under the same seed, decision for
    decision (the argmax of the network's Q-values; with a filter, load_policy's)."""
    import subprocess
    import sys
    import types

    import numpy as np
    import uavroute

    root = pathlib.Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, str(root / "scripts" / "fly_policy.py"), str(root / policy),
                        "--seed", "3", "--episodes", "2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line.startswith("episode ")]
    side = sidecar(root / policy)
    walls = (side.get("filter") or {}).get("walls", "none")
    assert f"safety filter {walls}" in r.stdout
    env = uavroute.make_env(types.SimpleNamespace(config_yaml=side["config"]))
    if walls == "none":
        module = torch.jit.load(str(root / policy))

        def act(raw):
            with torch.no_grad():
                return int(module(torch.from_numpy(np.asarray(raw, np.float32)[None])).argmax(1)[0])
    else:
        filtered = uavroute.load_policy(root / policy)
        act = filtered.act
    want = []
    for k in range(2):
        _, info = env.reset(seed=3 if k == 0 else None)
        if walls != "none":
            filtered.begin_episode()
        steps, ret = 0, 0.0
        while True:
            _, rew, term, trunc, info = env.step(act(info["raw_obs"]))
            steps, ret = steps + 1, ret + rew
            if term or trunc:
                break
        assert info["outcome"] in uavroute.OUTCOMES
        want.append(f"episode {k}: outcome {info['outcome']} after {steps} steps, return {ret:.3f}")
    assert lines == want, r.stdout


def test_one_sidecar_reader_for_every_python_caller(tmp_path):
    """uavroute.sidecar.read_sidecar: the sidecar of any export, and each malformed one
    refused naming the file and what is wrong (messages scripts/ensemble.py reports);
    the JSBSim eval reads sidecars with it (no copy of its own)."""
    import shutil

    from uavroute.jsbsim import eval as jeval
    from uavroute.sidecar import config_of, read_sidecar, sidecar_path

    root = pathlib.Path(__file__).resolve().parents[2]
    for model in ("default", "f16", "route_zones"):
        pt = root / "models" / model / "policy.pt"
        side = read_sidecar(pt, required=("raw_fields", "actions", "probe"))
        assert side == sidecar(pt) and sidecar_path(pt) == pt.with_suffix(".json")
        assert config_of(side).config_yaml == side["config"]
    assert not hasattr(jeval, "sidecar_of") and not hasattr(jeval, "fnv1a")
    with pytest.raises(FileNotFoundError, match="missing.pt' does not exist"):
        read_sidecar(tmp_path / "missing.pt")
    lone = tmp_path / "lone.pt"
    shutil.copy(root / "models" / "default" / "policy.pt", lone)
    with pytest.raises(FileNotFoundError, match="has no sidecar .*lone.json"):
        read_sidecar(lone)
    for text, says in (("[1, 2]", "not a uavroute policy sidecar"),
                       ("{not json", "not a readable JSON sidecar"),
                       ('{"format": "uavroute-policy"}', "lacks `version`"),
                       ('{"format": "uavroute-policy", "version": 2}', "lacks `config`"),
                       ('{"format": "uavroute-policy", "version": 2, "config": 7}', "`config` is not the YAML text")):
        lone.with_suffix(".json").write_text(text)
        with pytest.raises(ValueError, match=says):
            read_sidecar(lone, required=("format", "version"))
    # The JSBSim eval: the option named, and a sidecar without raw fields refused, not a KeyError.
    lone.with_suffix(".json").write_text('{"format": "uavroute-policy", "config": "seed: 1"}')
    with pytest.raises(ValueError, match=r"^--policy .*lone.pt: .*lacks `raw_fields`"):
        jeval.task_config(str(lone), None, [], None, None)
    with pytest.raises(FileNotFoundError, match=r"^--policy .*gone.pt: .*does not exist"):
        jeval.task_config(str(tmp_path / "gone.pt"), None, [], None, None)
