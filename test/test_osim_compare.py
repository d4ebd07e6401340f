"""Tests of muscle_ros.bench.osim_compare that need no OpenSim: jump detection, the
worst-error reduction, and the message when the optional peer is missing."""
import builtins

import numpy as np
import pytest

from muscle_ros.bench import osim_compare, peer_compare


def test_jumps_flags_only_a_step_beyond_its_neighbours():
    q = np.linspace(0.0, 1.0, 41)
    lengths = np.stack([0.30 + 0.02 * q, 0.25 - 0.01 * q ** 2], axis=1)
    lengths[25:, 0] += 2.5e-3                       # a 2.5 mm jump between samples 24 and 25
    jumps = osim_compare._jumps(lengths)
    assert np.flatnonzero(jumps[:, 0]).tolist() == [24]
    assert not jumps[:, 1].any()                    # a smooth curve never jumps


def test_worst_keeps_the_sign_of_the_largest_magnitude():
    err = np.array([[0.1, -0.2], [-0.3, 0.15], [0.2, 0.1]])
    assert peer_compare.worst(err).tolist() == [-0.3, -0.2]


def test_without_opensim_the_comparison_stops_with_a_message(monkeypatch):
    real_import = builtins.__import__

    def no_opensim(name, *args, **kwargs):
        if name == "opensim":
            raise ImportError("No module named 'opensim'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_opensim)
    with pytest.raises(SystemExit, match=r"needs the OpenSim python package \(pip install "
                                         r"opensim==4.6\), an optional peer"):
        osim_compare.opensim_lengths("arm26.osim", "r_elbow_flex", np.zeros(2), ["BRA"])


def test_worst_errors_leave_unconverged_updates_out():
    """An unconverged line is the solver's, not the model's: it takes no part in a worst
    length error, nor in a moment arm whose central difference touches it."""
    unconverged = np.array([False, False, True, False, False])
    assert peer_compare.converged_rows(unconverged).tolist() == [True, True, False, True, True]
    assert peer_compare.converged_rows(unconverged, moment_arm=True).tolist() == \
        [True, False, False, False, True]
