"""scripts/ensemble.py: the ensemble's Q-values are its members' mean, its sidecar's probe
is its own, `uavroute eval` flies it, and members of different tasks are refused."""
import json
import shutil
import subprocess
import sys

import pytest
import torch

from conftest import ROOT, uavroute

SCRIPT = ROOT / "scripts" / "ensemble.py"


def ensemble(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def members(tmp_path_factory):
    """Two tiny runs of one config on seeds 1 and 2, exported."""
    out = []
    for seed in (1, 2):
        run = tmp_path_factory.mktemp(f"member{seed}") / "tiny"
        uavroute("train", "--quiet", "--out", run, "--set", f"seed={seed}",
                 "--set", "training.episodes=10", "--set", "training.heldout_every=0",
                 "--set", "agent.warmup_steps=300", "--set", "env.max_steps=200")
        uavroute("export", "--checkpoint", run / "checkpoint.pt", "--out", run / "policy.pt")
        out.append(run / "policy.pt")
    return out


@pytest.fixture(scope="module")
def ens(members, tmp_path_factory):
    path = tmp_path_factory.mktemp("ens") / "policy.pt"
    r = ensemble(*members, "--out", path)
    assert r.returncode == 0, r.stderr
    return path


def test_q_is_the_mean_of_the_members(members, ens):
    side = json.loads(members[0].with_suffix(".json").read_text())
    width = len(side["raw_fields"])
    # Distances up to 60 km, angles over (-6, 6) rad: the members wrap angles themselves.
    scale = torch.tensor([60000.0 if f.endswith("_m") else 12.0 for f in side["raw_fields"]])
    shift = torch.tensor([0.0 if f.endswith("_m") else 6.0 for f in side["raw_fields"]])
    raw = torch.rand(256, width) * scale - shift
    qs = [torch.jit.load(str(m))(raw) for m in members]
    assert not torch.allclose(qs[0], qs[1]), "the seeds give different networks"
    q = torch.jit.load(str(ens))(raw)
    torch.testing.assert_close(q, (qs[0] + qs[1]) / 2, rtol=1e-6, atol=1e-6)


def test_the_vote_elects_the_majoritys_action_and_breaks_ties_by_the_mean(members, tmp_path):
    """Members m0, m1, m0: the vote is m0's argmax on every row, where the mean Q-value
    of the three is not; of m0 and m1 alone, where they differ (one vote each), the
    vote is whichever of their two choices has the higher mean Q."""
    side = json.loads(members[0].with_suffix(".json").read_text())
    gen = torch.Generator().manual_seed(0)
    raw = torch.rand(512, len(side["raw_fields"]), generator=gen) * 40000.0 - 20000.0
    q0, q1 = (torch.jit.load(str(m))(raw) for m in members)
    three, two = tmp_path / "three" / "policy.pt", tmp_path / "two" / "policy.pt"
    for path, chosen in ((three, (members[0], members[1], members[0])), (two, members)):
        r = ensemble(*chosen, "--rule", "vote", "--out", path)
        assert r.returncode == 0, r.stderr
        doc = json.loads(path.with_suffix(".json").read_text())
        assert (doc["ensemble_rule"], doc["ensemble_form"]) == ("vote", "stacked")
    votes = torch.jit.load(str(three))(raw)
    assert torch.equal(votes.argmax(1), q0.argmax(1))
    assert (votes.argmax(1) != ((2 * q0 + q1) / 3).argmax(1)).any(), "the rules differ somewhere"
    assert torch.equal(votes.floor().sum(1), torch.full((512,), 3.0)), "three votes a row"
    a0, a1, mean = q0.argmax(1), q1.argmax(1), (q0 + q1) / 2
    assert (a0 != a1).any()
    # A tie between the two chosen actions: the one of higher mean Q, never a third.
    rows = torch.arange(len(raw))
    expected = torch.where(mean[rows, a0] >= mean[rows, a1], a0, a1)
    assert torch.equal(torch.jit.load(str(two))(raw).argmax(1), expected)
    r = ensemble(*members, "--rule", "vote", "--set", "filter.walls=instant", "--set",
                 "filter.pursuit_prior=1", "--out", tmp_path / "prior" / "policy.pt")
    assert r.returncode != 0 and "pursuit_prior" in r.stderr


def test_plain_members_are_stacked_into_one_network_and_dueling_ones_are_looped(members, ens, tmp_path):
    """One batched matmul per layer over the members (the ensemble decides in about one
    member's time); a member that is no chain of affine layers and ReLUs (a dueling
    head) keeps the loop over the members, with the same mean."""
    assert json.loads(ens.with_suffix(".json").read_text())["ensemble_form"] == "stacked"
    graph = str(torch.jit.load(str(ens)).inlined_graph)
    assert "aten::baddbmm" in graph and graph.count("aten::addmm") == 0
    duel = []
    for seed in (1, 2):
        run = tmp_path / f"d{seed}"
        uavroute("train", "--quiet", "--out", run, "--set", f"seed={seed}", "--set", "agent.dueling=true",
                 "--set", "training.episodes=5", "--set", "training.heldout_every=0",
                 "--set", "agent.warmup_steps=300", "--set", "env.max_steps=100")
        uavroute("export", "--checkpoint", run / "checkpoint.pt", "--out", run / "policy.pt")
        duel.append(run / "policy.pt")
    out = tmp_path / "duel.pt"
    r = ensemble(*duel, "--out", out)
    assert r.returncode == 0, r.stderr
    assert json.loads(out.with_suffix(".json").read_text())["ensemble_form"] == "loop"
    raw = torch.tensor(json.loads(duel[0].with_suffix(".json").read_text())["probe"]["raw"])
    mean = sum(torch.jit.load(str(m))(raw) for m in duel) / 2
    torch.testing.assert_close(torch.jit.load(str(out))(raw), mean, rtol=1e-6, atol=1e-6)


def test_sidecar_probe_is_the_ensembles_and_lists_the_members(members, ens):
    side = json.loads(ens.with_suffix(".json").read_text())
    q = torch.jit.load(str(ens))(torch.tensor(side["probe"]["raw"]))
    torch.testing.assert_close(q, torch.tensor(side["probe"]["q"]), rtol=1e-6, atol=1e-6)
    listed = [(ens.parent / m["policy"]).resolve() for m in side["ensemble"]]
    assert listed == [m.resolve() for m in members]
    first = json.loads(members[0].with_suffix(".json").read_text())
    assert side["raw_fields"] == first["raw_fields"] and side["actions"] == first["actions"]


def test_uavroute_eval_flies_the_ensemble(ens, tmp_path):
    out = tmp_path / "ens.json"
    uavroute("eval", "--policy", ens, "--episodes", "20", "--no-reference", "--out", out)
    assert json.loads(out.read_text())["reports"][0]["episodes"] == 20


def test_an_ensemble_of_one_policy_twice_flies_as_that_policy(members, tmp_path):
    twice = tmp_path / "twice.pt"
    assert ensemble(members[0], members[0], "--out", twice).returncode == 0
    reports = {}
    for name, policy in (("member", members[0]), ("twice", twice)):
        out = tmp_path / f"{name}.json"
        uavroute("eval", "--policy", policy, "--episodes", "40", "--no-reference", "--out", out)
        r = json.loads(out.read_text())["reports"][0]
        reports[name] = (r["success_rate"], r["failures"], r["steps_to_success"])
    assert reports["twice"] == reports["member"]


def test_members_of_another_task_are_refused(members, tmp_path):
    other = tmp_path / "other.pt"
    shutil.copy(members[1], other)
    side = json.loads(members[1].with_suffix(".json").read_text())
    side["actions"] = side["actions"][::-1]
    other.with_suffix(".json").write_text(json.dumps(side))
    r = ensemble(members[0], other, "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "`actions`" in r.stderr, r.stderr
    side = json.loads(members[1].with_suffix(".json").read_text())
    side["config"] = side["config"].replace("max_steps: 200", "max_steps: 300")
    other.with_suffix(".json").write_text(json.dumps(side))
    r = ensemble(members[0], other, "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "another config" in r.stderr, r.stderr
    assert not (tmp_path / "e.pt").exists()


def test_bad_arguments_are_named(members, tmp_path):
    r = ensemble(members[0], "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "at least two" in r.stderr
    r = ensemble(members[0], tmp_path / "missing.pt", "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "missing.pt" in r.stderr
    lone = tmp_path / "lone.pt"
    shutil.copy(members[0], lone)
    r = ensemble(members[0], lone, "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "no sidecar" in r.stderr


def test_malformed_members_are_named(members, tmp_path):
    other = tmp_path / "other.pt"
    shutil.copy(members[1], other)
    for text, says in (("[1, 2]", "not a uavroute policy sidecar"),
                       ("{not json", "not a readable JSON sidecar"),
                       ('{"format": "uavroute-policy"}', "lacks `version`")):
        other.with_suffix(".json").write_text(text)
        r = ensemble(members[0], other, "--out", tmp_path / "e.pt")
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_a_module_that_is_not_its_sidecars_export_is_refused(members, tmp_path):
    swapped = tmp_path / "swapped.pt"
    shutil.copy(members[1], swapped)
    shutil.copy(members[0].with_suffix(".json"), swapped.with_suffix(".json"))
    r = ensemble(members[0], swapped, "--out", tmp_path / "e.pt")
    assert r.returncode == 2 and "not one export" in r.stderr, r.stderr


def test_out_may_not_overwrite_a_member(members, tmp_path):
    before = members[0].read_bytes()
    r = ensemble(members[0], members[1], "--out", members[0])
    assert r.returncode == 2 and "is the member" in r.stderr
    assert members[0].read_bytes() == before
    r = ensemble(members[0], members[1], "--out", tmp_path / "e.json")
    assert r.returncode == 2 and "must end in .pt" in r.stderr


def test_an_ensemble_of_a_batched_run_equals_one_of_its_seeds_trained_alone(members, ens, tmp_path):
    """`--batch` exports the seeds of a `train --seeds` folder and stacks them: a seed in
    a batch is its run alone, so the ensemble equals the one of the separate runs."""
    batch = tmp_path / "batch"
    uavroute("train", "--quiet", "--seeds", "1,2", "--out", batch,
             "--set", "training.episodes=10", "--set", "training.heldout_every=0",
             "--set", "agent.warmup_steps=300", "--set", "env.max_steps=200")
    path = tmp_path / "ens" / "policy.pt"
    r = ensemble("--batch", batch, "--members", "1,2", "--out", path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (path.parent / "members").glob("*.pt")) == ["seed1.pt", "seed2.pt"]
    side = json.loads(path.with_suffix(".json").read_text())
    assert (side["ensemble_form"], side["ensemble_rule"]) == ("stacked", "mean_q")
    raw = torch.tensor(side["probe"]["raw"], dtype=torch.float32)
    torch.testing.assert_close(torch.jit.load(str(path))(raw), torch.jit.load(str(ens))(raw), rtol=0, atol=0)
    r = ensemble("--batch", batch, "--members", "1,3", "--out", tmp_path / "bad" / "policy.pt")
    assert r.returncode == 2 and "[3] are not seeds of" in r.stderr, r.stderr
    r = ensemble("--batch", batch, "--members", "1,1", "--out", tmp_path / "bad" / "policy.pt")
    assert r.returncode == 2 and "names a seed twice" in r.stderr, r.stderr
    # Another batch's seed 1 is another network: its export may not replace the member.
    other = tmp_path / "other"
    uavroute("train", "--quiet", "--seeds", "1,2", "--out", other, "--set", "agent.lr=0.003",
             "--set", "training.episodes=10", "--set", "training.heldout_every=0",
             "--set", "agent.warmup_steps=300", "--set", "env.max_steps=200")
    r = ensemble("--batch", other, "--out", tmp_path / "ens" / "other.pt")
    assert r.returncode == 2 and "holds another network" in r.stderr, r.stderr
