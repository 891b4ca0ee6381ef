"""The report's motion-profile study: a snap-limited set-point within the polynomial's peaks
drives exact tracking on the stage, in less time."""

from __future__ import annotations

import numpy as np
import pytest

from mrff.reproduce.case_study import case_study
from mrff.reproduce.motion_profile_study import motion_profile_study


@pytest.fixture(scope="module")
def study():
    return motion_profile_study(case_study())


def test_profile_stays_within_the_polynomial_peaks_and_is_faster(study):
    # the polynomial itself satisfies the limits, so the time-optimal profile cannot be longer
    assert study.profile_duration < study.polynomial_duration
    assert study.aligned_duration >= study.profile_duration  # rounding phases up costs time
    # peaks read on the same grid; a derivative evaluated from the stored coefficients may
    # exceed its limit by rounding only
    assert np.all(study.profile_peaks <= study.limits * (1.0 + 1e-9))
    np.testing.assert_allclose(study.profile(np.array([study.profile.end]))[0], study.strokes)


def test_profile_tracks_exactly_at_frame_instants(study):
    relative = study.errors.frame / study.strokes
    assert np.all(relative <= 1e-12)
    assert np.all(study.errors.intersample > 1e3 * study.errors.frame)  # not exact between


def test_results_entry_is_consistent(study):
    entry = study.as_dict()
    assert entry["time_saved_s"] == pytest.approx(
        study.polynomial_duration - study.profile_duration
    )
    assert set(entry["limits"]) == set(study.polynomial.names)
