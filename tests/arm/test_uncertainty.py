"""Standard deviations that can be trusted: 95% intervals cover the truth about 95% of the time.

The counts here are about bench/coverage.py's quick ones (200 and 50 sessions in the full bench); the
bounds are 4 binomial standard deviations around 0.95, so the test fails when intervals are too
narrow or too wide by a fifth or more at these counts, and not by chance.
"""

from __future__ import annotations

import math

import pytest
from support import load_bench


def _band(count: int) -> tuple[float, float]:
    half = 4.0 * math.sqrt(0.95 * 0.05 / count)
    return 0.95 - half, min(0.95 + half, 1.0)


def test_95_percent_intervals_cover_the_truth_over_30_sessions(tmp_path):
    bench = load_bench("coverage")
    options, arm_options = bench.SCENARIOS["white noise"]
    coverage, factor = bench.coverage(tmp_path, 30, arm_options=arm_options, **options)
    for kind, (share, count) in coverage.items():
        assert count >= 30, kind   # at least one per session (beta: the one Hayati row)
        low, high = _band(count)
        assert low <= share <= high, f"{kind}: {share:.3f} of {count} (expected {low:.3f}..{high:.3f})"
    # pooled over every kind the band is narrow on both sides (intervals neither too short nor too long)
    total = sum(count for _, count in coverage.values())
    pooled = sum(share * count for share, count in coverage.values()) / total
    low, high = _band(total)
    assert low <= pooled <= high < 1.0, (pooled, total)
    assert factor == pytest.approx(1.0, abs=0.1)  # white noise needs no inflation


def test_intervals_stay_honest_when_the_noise_is_serially_correlated(tmp_path):
    """AR(1) noise with rho = 0.8: the effective-sample correction widens the intervals ~3x."""
    bench = load_bench("coverage")
    # the bench's 300 frames per sweep: at 150 the correction falls short (predicted TCP: 0.77 of 120 covered)
    options, arm_options = bench.SCENARIOS["AR(1) noise, rho 0.8"]
    coverage, factor = bench.coverage(tmp_path, 6, arm_options=arm_options, **options)
    assert factor > 5.0
    for kind, (share, count) in coverage.items():
        low, _ = _band(count)
        assert low - 0.05 <= share, f"{kind}: {share:.3f} of {count}"   # not overconfident
    # not far too wide either: pooled over every kind (hundreds of intervals), all of them covering would mean that
    pooled = sum(share * count for share, count in coverage.values()) / sum(count for _, count in coverage.values())
    assert pooled < 0.995, pooled


@pytest.mark.parametrize("scenario", ["no refinement (--no-refine)", "end-effector only"])
def test_the_closed_form_and_end_effector_only_sigma_paths_cover_too(tmp_path, scenario):
    """Two sigma paths of their own: the closed form's DH stds (propagated from the axis fits, no refinement; it
    reports no base, tool or TCP std) and a session whose only markers are the tool point and one on the last
    link (each sweep's axis from one or two markers, as a tracker sees an arm). 30 sessions each."""
    bench = load_bench("coverage")
    options, arm_options = bench.SCENARIOS[scenario]
    coverage, factor = bench.coverage(tmp_path, 30, arm_options=arm_options, **options)
    judged = {kind: (share, count) for kind, (share, count) in coverage.items() if count}
    expected = {"a", "alpha", "d", "theta", "beta"} | (set() if scenario.startswith("no refinement") else
                                                       {"base translation", "base rotation", "tool", "predicted TCP"})
    assert set(judged) == expected
    for kind, (share, count) in judged.items():
        low, high = _band(count)
        assert low <= share <= high, f"{kind}: {share:.3f} of {count} (expected {low:.3f}..{high:.3f})"
    total = sum(count for _, count in judged.values())
    pooled = sum(share * count for share, count in judged.values()) / total
    low, high = _band(total)
    assert low <= pooled <= high < 1.0, (pooled, total)
    assert math.isnan(factor) if scenario.startswith("no refinement") else factor == pytest.approx(1.0, abs=0.1)
