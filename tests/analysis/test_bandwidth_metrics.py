"""The bandwidth metrics (metrics.extra) on the paper's bandwidth lessons: the
measured and predicted numbers of Section 5."""

from __future__ import annotations

from lesson_runs import main_run, preset_run


def test_afe_bandwidth_near_the_papers_209() -> None:
    m = main_run("paper-afe-bandwidth")[2]["metrics"]
    assert abs(m["afe_bandwidth_rad_s"] - 209.0) / 209.0 < 0.05
    assert m["afe_bandwidth_prediction_error"] < 0.01
    assert abs(m["afe_dc_gain"] - 1.0) < 1e-3


def test_force_loop_bandwidths_follow_ke_kf() -> None:
    m = main_run("paper-force-bandwidth")[2]["metrics"]
    assert abs(m["force_loop_bandwidth_rad_s"] - 6.32) / 6.32 < 0.05
    m7 = preset_run("paper-force-bandwidth", "paper-7000")["metrics"]
    assert 0.85 < m7["force_loop_bandwidth_rad_s"] / 33.11 < 1.0
    assert m7["force_loop_bandwidth_prediction_error"] < 0.01
