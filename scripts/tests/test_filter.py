"""The safety filter from Python (uavroute.load_policy, uavroute._native.SafetyFilter,
scripts/ensemble.py --set filter.*): the network in torch, the decision the Rust
filter's, so Python decides exactly as `uavroute eval` does."""
import json
import math
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

import uavroute
from uavroute import BaselinePolicy, UavRouteEnv, _native

from conftest import ROOT, uavroute as run_bin

torch = pytest.importorskip("torch")

F16 = ROOT / "models" / "f16"
MEMBERS = [F16 / "members" / f"seed{k}.pt" for k in range(1, 11)]
DATA = pathlib.Path(__file__).parent / "data"


def ensemble(out, *flags, members=MEMBERS):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "ensemble.py"), *map(str, members),
                           *flags, "--out", str(out)], cwd=ROOT, capture_output=True, text=True)


def test_the_shipped_f16_decides_as_its_version_2_graph_did():
    """4000 states (a quarter anywhere, the rest within 5 km of a wall, every bank of
    the library settled and in flight), decided by the version-2 models/f16, whose
    graph carried the TorchScript rolling shield: the network behind the Rust filter
    takes the same maneuver on every one, and the filter changes some by each cause."""
    d = np.load(DATA / "f16_v2_decisions.npz")
    policy = uavroute.load_policy(F16 / "policy.pt")
    a, net, cause, _ = policy.decide(d["raw"], d["command"])
    assert np.array_equal(a, d["action"])
    assert set(np.unique(cause)) == {0, 1, 2, 3}, np.bincount(cause)
    assert (a != net).sum() == (cause > 0).sum()


def test_load_policy_flies_the_maneuvers_uavroute_simulate_flies(tmp_path):
    """models/f16 from 12 starts (half of them evaluation seed 1's wall starts, where
    the filter acts): the Python env behind load_policy (the filter remembering its own
    command in flight) and `uavroute simulate` (the filter in Rust) fly the same
    maneuver at every decision. The roll ranges are shrunk to their centre, so that both
    fly the same aircraft from a start made by hand."""
    pt = tmp_path / "centre.pt"
    r = ensemble(pt, *[f"--set={k}" for k in (
        "filter.walls=rolling", "filter.pursuit_prior=1", "filter.keep_winning_pursuit=true",
        "scenario.roll.tau_s=[0.125,0.125]", "scenario.roll.max_rate_deg_s=[97.5,97.5]",
        "scenario.roll.delay_s=[0.27,0.27]")])
    assert r.returncode == 0, r.stderr
    policy = uavroute.load_policy(pt)
    env = UavRouteEnv(policy.config)
    starts = env.episode_starts(1000, 1, "eval")
    names = env.action_names
    changed = 0
    for j in (521, 927, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9):
        n, e, psi = (float(v) for v in starts[j])
        deg = float(np.degrees(psi))
        csv = tmp_path / f"{j}.csv"
        run_bin("simulate", "--policy", pt, f"--start={n!r},{e!r},{deg!r}", "--out", csv)
        rust = [line.split(",")[4] for line in csv.read_text().splitlines()[2:]]
        # The heading as simulate reads it (degrees to radians as Rust's to_radians).
        _, info = env.reset(options={"start": [n, e, deg * (math.pi / 180.0)]})
        policy.begin_episode()
        ours = []
        while True:
            a, net, cause, _ = policy.decide(info["raw_obs"])
            ours.append(names[int(a[0])])
            changed += int(cause[0] > 0)
            _, _, term, trunc, info = env.step(int(a[0]))
            if term or trunc:
                break
        assert ours == rust, j
    assert changed > 0


def test_in_the_point_mass_the_filter_wins_wall_starts_pursuit_and_the_network_lose():
    """Evaluation seed 1's episodes 521 and 927 (docs/jsbsim.md), in the point mass:
    pursuit and the network alone turn into the wall during the roll-in; models/f16,
    the network behind the filter, does not."""
    policy = uavroute.load_policy(F16 / "policy.pt")
    env = UavRouteEnv(policy.config)
    starts = env.episode_starts(1000, 1, "eval")
    pursuit = BaselinePolicy("pursuit", policy.config)

    def fly(act, start):
        _, info = env.reset(options={"start": start})
        policy.begin_episode()
        while True:
            _, _, term, trunc, info = env.step(act(info["raw_obs"]))
            if term or trunc:
                return info["outcome"]

    alone = lambda raw: int(policy.q_values(raw).argmax())  # noqa: E731
    for j in (521, 927):
        assert fly(lambda r: pursuit.act(r, 0), starts[j]) == "left_area"
        assert fly(alone, starts[j]) == "left_area"
        assert fly(policy.act, starts[j]) == "success"


def test_the_graph_is_the_network_alone_and_the_sidecar_names_the_filter():
    side = json.loads((F16 / "policy.json").read_text())
    assert side["version"] == 3 and "shield" not in side
    assert side["filter"] == {"walls": "rolling", "pursuit_prior": 1.0, "keep_winning_pursuit": True}
    raw = torch.tensor(side["probe"]["raw"], dtype=torch.float32)
    with torch.no_grad():
        q = torch.jit.load(str(F16 / "policy.pt"))(raw)
        mean = torch.stack([torch.jit.load(str(m))(raw) for m in MEMBERS]).mean(0)
    assert torch.allclose(q, mean, atol=1e-6) and bool((q > -1e8).all())


def test_a_version_2_policy_with_a_graph_shield_is_refused_with_the_fix(tmp_path):
    pt = tmp_path / "old.pt"
    shutil.copy(F16 / "policy.pt", pt)
    side = json.loads((F16 / "policy.json").read_text())
    side.update(version=2, shield={"kind": "rolling_walls"})
    pt.with_suffix(".json").write_text(json.dumps(side))
    with pytest.raises(ValueError, match="ensemble.py"):
        uavroute.load_policy(pt)
    r = run_bin("eval", "--policy", pt, "--episodes", 2, check=False)
    assert r.returncode != 0 and "ensemble.py" in r.stderr and "panicked" not in r.stderr


def test_ensemble_sets_the_filter_in_config_and_sidecar_and_refuses_bad_values(tmp_path):
    one = [MEMBERS[0]]
    r = ensemble(tmp_path / "f.pt", "--set", "filter.walls=rolling", members=one)
    assert r.returncode == 0, r.stderr
    side = json.loads((tmp_path / "f.json").read_text())
    assert side["filter"]["walls"] == "rolling" and "walls: rolling" in side["config"]
    for flag, says in (("filter.pursuit_prior=-1", "filter.pursuit_prior"),
                       ("filter.walls=sideways", "filter.walls"),
                       ("filter.nope=1", "nope"),
                       ("filter.walls", "KEY=VALUE")):
        r = ensemble(tmp_path / "g.pt", "--set", flag, members=one)
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, (flag, r.stderr)
    assert not (tmp_path / "g.pt").exists()


def test_the_native_filter_checks_its_input():
    f = _native.SafetyFilter(config_text=json.loads((F16 / "policy.json").read_text())["config"])
    raw = np.zeros((2, 7), np.float32)
    with pytest.raises(ValueError, match="shape"):
        f.choose(raw, np.zeros((2, 4)))
    with pytest.raises(ValueError, match="finite"):
        f.choose(np.full((2, 7), np.nan, np.float32), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="command"):
        f.choose(raw, np.zeros((2, 5)), np.zeros(3))
    with pytest.raises(ValueError, match="none"):
        _native.SafetyFilter()
    with pytest.raises(ValueError, match="roll"):
        _native.SafetyFilter(overrides=["filter.walls=rolling"])
