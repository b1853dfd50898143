"""scripts/loss_causes.py: each phase on a synthetic flight, and only the losses the other completes."""
import json
import math
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import loss_causes  # noqa: E402


def flight(headings, start=(-20_000.0, 0.0), v=200.0):
    """Points of a flight on the given headings (ψ from North, positive West), 1 s apart."""
    x, z = start
    pts = [{"north": x, "east": z, "psi": headings[0]}]
    for psi in headings:
        x, z = x + v * math.cos(psi), z - v * math.sin(psi)
        pts.append({"north": x, "east": z, "psi": psi})
    return pts


def episode(k, outcome, points, waypoints=((-16_000.0, 0.0), (0.0, 0.0))):
    return {"episode": k, "outcome": outcome, "capture": 1000.0, "waypoints": [list(w) for w in waypoints],
            "points": points}


def test_each_phase_and_only_the_losses_the_other_completes(tmp_path, capsys):
    straight = [0.0] * 10
    capture_then_5 = [0.0] * 25  # passes waypoint 1 (4 km ahead) at decision ~15
    loop = [0.0] * 30 + [0.139 * k for k in range(60)]  # a hard turn through 8.3 rad
    en_route = [0.0] * 30 + [0.3] * 20
    mine = [episode(0, "left_area", flight(straight)),
            episode(1, "entered_zone", flight(capture_then_5)),
            episode(2, "timeout", flight(loop), waypoints=((20_000.0, 20_000.0), (0.0, 0.0))),
            episode(3, "entered_zone", flight(en_route), waypoints=((20_000.0, 20_000.0), (0.0, 0.0))),
            episode(4, "entered_zone", flight(straight)),  # the other loses it too: not counted
            episode(5, "success", flight(straight))]
    other = [dict(e, outcome="success") for e in mine]
    other[4]["outcome"] = "entered_zone"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"episodes": mine}))
    b.write_text(json.dumps({"episodes": other}))
    phases = {e["episode"]: loss_causes.phase(e, 20, 100) for e in mine}
    assert phases[0] == "start" and phases[1] == "after a capture"
    assert phases[2] == "circling" and phases[3] == "en route"
    loss_causes.main([str(a), str(b)])
    out = capsys.readouterr().out
    assert out.startswith("4 of 6 episodes lost")
    assert "| start | 0 | 1 | 0 | 1 | 0 |" in out and "| circling | 0 | 0 | 1 | 1 | 2 |" in out
