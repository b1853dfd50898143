"""scripts/wall_returns.py: the wall episodes it reports and their discounted returns."""
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
uavroute = pytest.importorskip("uavroute")
import wall_returns  # noqa: E402


def test_pursuit_leaves_and_the_wall_rule_wins_and_the_failure_reward_moves_only_leaving():
    # The first 1000 evaluation episodes hold two of pursuit's wall losses (19 and 838).
    plain, gamma = wall_returns.wall_episodes(uavroute.make_env(), 1000)
    assert [r[0] for r in plain] == [19, 838]
    for _, base, best in plain:
        assert base[0] == "left_area" and best[0] == "success"
        assert best[1] > base[1]
    harsh, _ = wall_returns.wall_episodes(uavroute.make_env(reward__failure=-20.0), 1000)
    for (_, b0, w0), (_, b1, w1) in zip(plain, harsh):
        # Same flights; leaving now costs 20 more, discounted to the decision it happens on.
        assert (b1[0], b1[1], w1[1]) == (b0[0], b0[1], w0[1])
        assert b1[2] - b0[2] == pytest.approx(-20.0 * gamma ** (b0[1] - 1), rel=1e-9)
        assert w1[2] == pytest.approx(w0[2], abs=1e-12)
