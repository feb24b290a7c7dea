"""Controllers over several plant seeds: spreads, and scores of windows of a run."""

from __future__ import annotations

import pytest

from pedestal_core.calibration import PlantSetup
from pedestal_core.compare import compare_over_seeds, window_itae, windows
from pedestal_core.control import TABLE_III_PI
from pedestal_core.itae import itae
from pedestal_core.simulate import SimConfig, prepare, run_scores, simulate
from pedestal_core.trajectory import paper_exp


def test_the_spread_is_over_the_seeds_runs() -> None:
    traj = paper_exp(6.0)
    cmp = compare_over_seeds(traj, {"PI": TABLE_III_PI}, PlantSetup(), (0, 1, 2))
    totals = [run_scores(prepare(traj, config=SimConfig(seed=s)), TABLE_III_PI) for s in (0, 1, 2)]
    for pose in ("measured", "true"):
        values = [sc.total_itae(pose) for sc in totals]
        s = cmp["PI"][pose]["itae_total"]
        assert (s.low, s.high) == (min(values), max(values))
        assert s.mean == pytest.approx(sum(values) / 3, rel=1e-12)
        w = cmp["PI"][pose]["pitch_width_deg"]
        assert w.low > 0 and w.low <= w.mean <= w.high
    with pytest.raises(ValueError, match="at least one plant seed"):
        compare_over_seeds(traj, {"PI": TABLE_III_PI}, PlantSetup(), ())


def test_windows_of_a_run_add_up_to_its_itae() -> None:
    r = simulate(paper_exp(8.0), TABLE_III_PI)
    whole = window_itae(r, 0.0, 8.0)
    total = itae(r.t_s, abs(r.pitch_error_deg) + abs(r.azimuth_error_deg))
    assert whole == pytest.approx(total, rel=1e-12)
    assert whole == pytest.approx(r.scores.total_itae("measured"), rel=1e-9)
    assert window_itae(r, 0.0, 8.0, "true") == pytest.approx(r.scores.total_itae("true"),
                                                            rel=1e-9)
    w = windows(8.0)
    assert w["start-up"] == (0.0, 3.0) and w["pitch reversal"][0] < 5.236 < w["pitch reversal"][1]
    assert "pitch reversal" not in windows(4.0)
