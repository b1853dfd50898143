"""Shared fixtures: a tiny training run made by the release binary, and its export."""
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "uavroute"


def uavroute(*args, check=True):
    """Runs the binary; returns the CompletedProcess."""
    return subprocess.run([str(BIN), *map(str, args)], cwd=ROOT, capture_output=True, text=True, check=check)


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "tiny"
    uavroute(
        "train", "--quiet", "--out", out,
        "--set", "training.episodes=40", "--set", "training.heldout_every=20",
        "--set", "training.heldout_episodes=20", "--set", "training.checkpoint_every=20",
        "--set", "agent.warmup_steps=300", "--set", "env.max_steps=300",
        "--set", "logging.learner_every=10",
    )
    return out


@pytest.fixture(scope="session")
def exported(run_dir):
    policy = run_dir / "policy.pt"
    uavroute("export", "--checkpoint", run_dir / "best.pt", "--out", policy)
    return policy


@pytest.fixture(scope="session")
def exported_all(tmp_path_factory):
    """A tiny run and its export for every encoding (the area one with a dueling head)."""
    out = {}
    for encoding in ("paper", "relative", "area"):
        run = tmp_path_factory.mktemp(f"run-{encoding}") / "tiny"
        uavroute(
            "train", "--quiet", "--out", run,
            "--set", "training.episodes=10", "--set", "training.heldout_every=0",
            "--set", "agent.warmup_steps=300", "--set", "env.max_steps=200",
            "--set", f"observation.encoding={encoding}",
            "--set", f"agent.dueling={'true' if encoding == 'area' else 'false'}",
        )
        policy = run / "policy.pt"
        uavroute("export", "--checkpoint", run / "best.pt", "--out", policy)
        out[encoding] = policy
    return out
