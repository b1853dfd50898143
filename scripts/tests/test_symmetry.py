"""scripts/symmetry.py: the mirror image of states and maneuvers, and a symmetric rule
measured as symmetric."""
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

spec = importlib.util.spec_from_file_location("symmetry", ROOT / "scripts" / "symmetry.py")
symmetry = importlib.util.module_from_spec(spec)
spec.loader.exec_module(symmetry)


def test_the_mirror_negates_azimuths_and_the_east_offset_and_swaps_left_and_right():
    fields = ["d_t_m", "psi_t_rad", "psi_rad", "dx_north_m", "dz_east_m", "wp1_d_m", "wp1_psi_t_rad",
              "waypoints_left", "zone1_edge_m", "zone1_psi_t_rad", "zone1_radius_m"]
    actions = ["level", "right", "left", "slight_right", "slight_left"]
    sign, mirrored = symmetry.mirror_map(fields, actions)
    assert sign.tolist() == [1, -1, -1, 1, -1, 1, -1, 1, 1, -1, 1]
    assert mirrored.tolist() == [0, 2, 1, 4, 3]
    assert (mirrored[mirrored] == np.arange(5)).all()
    with pytest.raises(SystemExit, match="wind_dir_rad"):
        symmetry.mirror_map(fields + ["wind_dir_rad"], actions)


def test_a_mirror_symmetric_rule_agrees_with_its_mirror_everywhere(tmp_path):
    out = tmp_path / "sym.json"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "symmetry.py"), "zone_gap_pursuit", "--config",
                    str(ROOT / "configs" / "route_zones.yaml"), "--episodes", "40", "--out", str(out)],
                   check=True, capture_output=True, text=True)
    doc = json.loads(out.read_text())
    assert doc["states"] > 4000 and doc["near_zone_states"] > 200
    assert doc["agreement"] == 1.0 == doc["agreement_near_zones"]


def test_a_network_that_did_not_learn_the_symmetry_scores_below_one(tmp_path):
    out = tmp_path / "sym.json"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "symmetry.py"), str(ROOT / "models" / "default" / "policy.pt"),
                    "--episodes", "40", "--out", str(out)], check=True, capture_output=True, text=True)
    doc = json.loads(out.read_text())
    assert doc["states"] > 2000 and 0.2 < doc["agreement"] < 0.9
    assert doc["near_zone_states"] == 0 and doc["agreement_near_zones"] is None
