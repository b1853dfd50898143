"""The headroom of routes through zones: the proven-lost search from Python and
scripts/headroom.py."""
import json
import subprocess
import sys

import numpy as np
import pytest

import uavroute
from conftest import ROOT

CONFIG = ROOT / "configs" / "route_zones.yaml"
# Eight zones: more starts beside a zone, so that lost ones occur in few episodes.
CROWDED = {"scenario__zones__count": 8}
BUDGET = 100_000  # decisions searched per start: the few undecided ones cost the most


def test_no_baseline_completes_an_episode_the_search_calls_lost():
    verdicts = np.array(uavroute.lost_on_the_way(CONFIG, episodes=600, seed=711, budget=BUDGET, **CROWDED))
    assert set(verdicts) <= {"lost", "not_proven", "undecided"}
    lost = verdicts == "lost"
    assert 3 <= lost.sum() < 100, lost.sum()
    for name in ("zone_gap_pursuit", "zone_pursuit", "waypoint_pursuit"):  # tangent_graph: slow with 8 zones
        r = uavroute.evaluate(name, CONFIG, episodes=600, seed=711, reference=False, **CROWDED)
        won = np.asarray(r["outcomes"]) == "success"
        assert not (won & lost).any(), name
        assert won.sum() > 450, name
    # A search cut short is no answer; a horizon of one decision proves less.
    short = np.array(uavroute.lost_on_the_way(CONFIG, episodes=600, seed=711, budget=1, **CROWDED))
    assert (short == "undecided").all()
    one = np.array(uavroute.lost_on_the_way(CONFIG, episodes=600, seed=711, horizon=1, budget=BUDGET, **CROWDED))
    assert (one == "lost").sum() <= lost.sum()


def test_the_search_refuses_what_it_cannot_prove():
    with pytest.raises(ValueError, match="scenario.wind.enabled=false"):
        uavroute.lost_on_the_way(CONFIG, episodes=10, scenario__wind__enabled=True)
    with pytest.raises(ValueError, match="horizon and budget"):
        uavroute.lost_on_the_way(CONFIG, episodes=10, horizon=0)


def test_the_headroom_script_counts_each_baselines_losses_beyond_the_proven(tmp_path):
    out = tmp_path / "h"
    p = subprocess.run([str(a) for a in (sys.executable, ROOT / "scripts" / "headroom.py", CONFIG, "--seeds", "711,712",
                        "--episodes", "300", "--budget", BUDGET, "--out", out)],
                       capture_output=True, text=True, check=True)
    doc = json.loads((out / "headroom.json").read_text())
    assert doc["seeds"] == [711, 712] and len(doc["lost"]) == 2
    assert list(doc["baselines"]) == uavroute.baselines(CONFIG)
    for name, b in doc["baselines"].items():
        for won, beyond, lost, undecided in zip(b["completed"], b["lost_beyond_proven"], doc["lost"],
                                                doc["undecided"]):
            assert won + beyond + lost == 300, name
    assert "| `zone_gap_pursuit` |" in p.stdout and (out / "headroom.md").read_text() == p.stdout
    bad = subprocess.run([sys.executable, ROOT / "scripts" / "headroom.py", "--seeds", "x"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "--seeds takes comma-separated integers" in bad.stderr
