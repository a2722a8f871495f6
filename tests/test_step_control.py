"""Step control that depends on where the integration stands, not on the horizon: the
step floor relative to the current time (csrc/radau5.c), timers at tiny delays, and the
signals' step cap only where a signal acts (generated vib_time_scale, csrc/hybrid.c)."""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa import Scenario, SimulationError, _core, simulate
from vibrissa.model.signals import GUST_REACH


def _steps_until(scenario, t_stop, **options):
    """Accepted step points of ``scenario`` up to ``t_stop`` (s), also from a run that
    stops early (max_steps); the run must have passed t_stop."""
    try:
        traj = simulate(scenario, **options)
    except SimulationError as exc:
        assert exc.reason == "max_steps", exc
        traj = exc.trajectory
    assert traj.t[-1] >= t_stop, (traj.status, traj.t[-1])
    return traj.t[traj.t <= t_stop]


# ----------------------------------------------------------------------------- the floor
def test_step_floor_does_not_depend_on_the_horizon():
    """Issue 13: with the floor 16 eps max(|t|, |t_stop|) the passive dual case stopped
    with step_too_small at t = 0.059 s for t_end = 1e6 s (floor 3.6e-9 s, above the steps
    of the square-root law's sliding), while t_end = 1e5 worked. The floor is now
    16 eps |t|: over the same first second the three horizons take the same steps."""
    short = _steps_until(Scenario.paper("passive", "dual", t_end=1.0), 1.0)
    long5 = _steps_until(Scenario.paper("passive", "dual", t_end=1e5), 1.0, max_steps=100_000)
    long6 = _steps_until(Scenario.paper("passive", "dual", t_end=1e6), 1.0, max_steps=100_000)
    assert len(short) > 10_000  # the sliding phases: ~33 600 steps in the first second
    for t in (long5, long6):
        assert 0.5 * len(short) <= len(t) <= 2.0 * len(short)
    # nothing but the horizon differs, and it does not enter the step control
    np.testing.assert_array_equal(long5, long6)


def test_step_to_a_tiny_horizon_ends_exactly_there():
    r = _core.test_problem("prothero", np.zeros(1), 1e-300, None, 1e-6, 1e-9, -10.0, 100)
    assert r["status"] == 0 and r["t_stop"] == 1e-300


# ----------------------------------------------------------------------------- tiny delays
@pytest.mark.parametrize("adaptor", ["decay", "dual"])
@pytest.mark.parametrize("t_d", [1e-15, 1e-16, 1e-300, 5e-324])
def test_tiny_dwell_times_run(adaptor, t_d):
    """Issue 13: t_d <= 1e-15 s made every decay/dual run fail with step_too_small at
    t = t_d (the first step, cut to t_d, left a proposal below the floor that never
    regrew). A dwell below the event time tolerance (1e-12 s here) expires at once."""
    s = Scenario.paper("passive", adaptor, t_d=t_d, t_end=0.05)
    traj = simulate(s)
    assert traj.status == "ok" and traj.t[-1] == 0.05
    assert traj.entries[0] == 0.0  # e(0) = 0: inside from the start
    assert 0.0 <= traj.decay_starts[0] <= t_d + 1e-12
    assert np.all(np.isfinite(traj.k))


@pytest.mark.parametrize("t_d", [1e-11, 1e-9, 1e-6])
def test_short_dwell_times_above_the_tolerance_are_exact(t_d):
    traj = simulate(Scenario.paper("passive", "decay", t_d=t_d, t_end=0.05))
    assert traj.decay_starts[0] == t_d


def test_tiny_dwell_after_a_late_entry():
    """A dwell shorter than the spacing of floating-point times at t_E (t_E + t_d == t_E)
    expires at once as well."""
    s = Scenario.paper("passive", "decay", phi0=0.5, t_d=1e-17, t_end=2.0)
    traj = simulate(s)
    assert traj.entries[0] > 0.0
    assert traj.decay_starts[0] == traj.entries[0]


# ----------------------------------------------------------------------------- the gust's cap
def _gust_interval(s):
    return s.gust_time - GUST_REACH * s.gust_width, s.gust_time + GUST_REACH * s.gust_width


def test_short_gust_caps_the_steps_only_near_it():
    """Issue 13: gust_width = 1e-3 s capped every step at 1e-4 s over the whole horizon
    (977 steps became 400 073). Now only on [t_g - 6 w, t_g + 6 w]: the step count stays
    within 2x of the wide gust's, and the gust is still resolved there."""
    wide = simulate(Scenario.paper("passive", "monotone"))
    s = Scenario.paper("passive", "monotone", gust_width=1e-3)
    short = simulate(s)
    calm = simulate(Scenario.paper("passive", "monotone", gust_amp=0.0))
    assert short.stats["accepted"] <= 2 * wide.stats["accepted"]
    lo, hi = _gust_interval(s)
    assert lo in short.t  # a step ends where the cap starts
    inside = short.t[(short.t >= lo) & (short.t <= hi)]
    assert len(inside) >= 12 * s.gust_width / (0.1 * s.gust_width)
    assert np.max(np.diff(inside)) <= 0.1 * s.gust_width * (1 + 1e-9)
    # the gust acted: k ends measurably above the calm run's (2 N for ~2 ms)
    assert short.k[-1] != calm.k[-1]
    assert abs(short.k[-1] - calm.k[-1]) > 1e-5 * calm.k[-1]


@pytest.mark.parametrize("changes", [dict(t_end=2.0, gust_width=6.7e-6),  # after the horizon
                                     dict(t_end=2.0, gust_time=-1.0, gust_width=1e-3)])  # before it
def test_gust_outside_the_horizon_caps_nothing(changes):
    """Issue 13: a gust outside [0, t_end] still capped the step (gust_width 6.7e-6 with
    t_end = 2: 3 M steps). Its force is exactly 0 in the horizon, and the run is the same
    as without it, step for step."""
    s = Scenario.paper("passive", "monotone", **changes)
    traj = simulate(s)
    calm = simulate(s.replace(gust_amp=0.0))
    assert traj.stats["accepted"] == calm.stats["accepted"] < 1000
    np.testing.assert_array_equal(traj.t, calm.t)
    np.testing.assert_array_equal(traj.k, calm.k)


def test_papers_gust_keeps_its_cap_where_it_acts():
    """The paper's gust (width 1 s at 20 s) caps the steps at 0.1 s on [14, 26] s."""
    s = Scenario.paper("passive", "monotone")
    traj = simulate(s)
    lo, hi = _gust_interval(s)
    assert (lo, hi) == (14.0, 26.0) and lo in traj.t
    inside = traj.t[(traj.t >= lo) & (traj.t <= hi)]
    assert np.max(np.diff(inside)) <= 0.1 + 1e-12


# ----------------------------------------------------------------------------- test problem
def test_test_problem_reports_a_non_finite_start_as_a_status():
    """Issue 13: a right-hand side that is not finite at y0 raised MemoryError."""
    r = _core.test_problem("vdp", np.array([1e200, 1e200]), 1.0, None, 1e-6, 1e-9, 10.0, 100)
    assert r["status"] == 4  # R5_BAD_INPUT
    assert r["t_stop"] == 0.0
    np.testing.assert_array_equal(np.frombuffer(r["t"]), [0.0])
    np.testing.assert_array_equal(np.frombuffer(r["y"]), [1e200, 1e200])
    r = _core.test_problem("vdp", np.array([1e200, 1e200]), 1.0, np.array([0.0, 0.5]), 1e-6,
                           1e-9, 10.0, 100)
    assert r["status"] == 4 and r["t"] is None
    assert np.isnan(np.frombuffer(r["y"])).all()


@pytest.mark.parametrize("t_end", [5e-324, 1e-310, 1e-300, 1e-100])
def test_tiny_horizons_end_exactly_there(t_end):
    """A horizon so short that the stage system cannot be formed (gam/h overflows below
    ~2e-308 s) is one explicit step; no step_too_small at t = 0."""
    for adaptor in ("monotone", "dual"):
        traj = simulate(Scenario.paper("foveal", adaptor, t_end=t_end))
        assert traj.status == "ok" and traj.t[-1] == t_end
        assert np.all(np.isfinite(traj.k))
