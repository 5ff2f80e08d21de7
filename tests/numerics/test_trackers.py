"""porefluid.numerics.trackers: what each observer records from the states it is handed."""

import numpy as np
import pytest

from porefluid.numerics.trackers import (
    ExtremesTracker,
    ProbeTracker,
    ProgressTracker,
    SnapshotTracker,
    StepState,
    TrajectoryTracker,
)


def state(step, time, pressure, log_packing=None, **values):
    defaults = dict(time_step=1e-5, penetration=1e-3 * step, speed=2.0 - 0.1 * step, acceleration=-100.0 * step,
                    contact_radius=1e-3 * step, contact_pressure=-10.0 * step, coupling_iterations=3,
                    cavitating_cells=0)
    defaults.update(values)
    return StepState(step=step, time=time, pressure=np.asarray(pressure, float), log_packing_fraction=log_packing,
                     **defaults)


def run(tracker, states):
    tracker.start(states[0])
    for s in states[1:]:
        tracker.handle(s)
    tracker.finish(states[-1])
    return tracker


def test_packing_fraction_is_computed_from_its_logarithm():
    assert state(0, 0.0, [0.0]).packing_fraction is None
    np.testing.assert_allclose(state(0, 0.0, [0.0], np.log([0.6, 0.585])).packing_fraction, [0.6, 0.585],
                               rtol=1e-15)


def test_trajectory_holds_every_state_in_order():
    states = [state(k, 1e-5 * k, [0.0]) for k in range(4)]
    arrays = run(TrajectoryTracker(), states).arrays()
    np.testing.assert_allclose(arrays["time"], [0.0, 1e-5, 2e-5, 3e-5])
    np.testing.assert_allclose(arrays["velocity"], [2.0, 1.9, 1.8, 1.7])
    np.testing.assert_allclose(arrays["contact_pressure"], [0.0, -10.0, -20.0, -30.0])
    assert set(arrays) == {"time", "penetration", "velocity", "acceleration", "contact_radius", "contact_pressure",
                           "time_step", "coupling_iterations", "cavitating_cells", "pressure_force",
                           "vapour_volume", "contact_packing_fraction"}
    assert TrajectoryTracker().arrays()["time"].shape == (0,)


def test_probes_apply_their_weights():
    weights = np.array([[0.25, 0.75, 0.0], [0.0, 0.0, 1.0]])
    probes = run(ProbeTracker([[0.0, -0.01], [0.0, -0.02]], weights),
                 [state(0, 0.0, [0.0, 0.0, 0.0]), state(1, 1.0, [4.0, 8.0, -2.0])])
    np.testing.assert_allclose(probes.values(), [[0.0, 0.0], [7.0, -2.0]])
    assert probes.positions.shape == (2, 2)


def test_snapshots_at_the_first_step_past_each_wanted_time_and_the_last():
    snapshots = SnapshotTracker(3, end_time=1.0, store_packing=True)  # wanted at 0, 0.5, 1
    times = [0.0, 0.2, 0.45, 0.6, 0.7, 0.95]
    run(snapshots, [state(k, t, [t], np.log([0.6])) for k, t in enumerate(times)])
    # 0 at the start, 0.5 at t = 0.6; the run ended at 0.95 before 1.0: its last state is kept.
    assert snapshots.times == [0.0, 0.6, 0.95]
    np.testing.assert_allclose(np.ravel(snapshots.pressure), [0.0, 0.6, 0.95])
    np.testing.assert_allclose(np.ravel(snapshots.packing), 0.6, rtol=1e-15)


def test_snapshots_copy_the_live_arrays_and_store_once_per_step():
    live = np.zeros(2)
    snapshots = SnapshotTracker(5, end_time=1.0, store_packing=False)  # 0, 0.25, 0.5, 0.75, 1
    snapshots.start(state(0, 0.0, live))
    live = live.copy()
    big = state(1, 0.8, live)  # one long step passes three wanted times: stored once
    big.pressure[:] = 5.0
    snapshots.handle(big)
    big.pressure[:] = 9.0  # the solver reuses its arrays: the snapshot must not change
    snapshots.finish(big)
    assert snapshots.times == [0.0, 0.8]  # finish adds nothing: the last state is already stored
    np.testing.assert_allclose(snapshots.pressure[1], 5.0)
    assert snapshots.packing == []
    none = SnapshotTracker(0, end_time=1.0, store_packing=False)
    run(none, [state(0, 0.0, [0.0]), state(1, 1.0, [1.0])])
    assert none.times == []


def test_extremes_keep_the_signed_peak_and_when():
    extremes = run(ExtremesTracker(), [state(0, 0.0, [0.0, 0.0]), state(1, 0.1, [-3.0, 1.0]),
                                       state(2, 0.2, [-1.0, 2.5]), state(3, 0.3, [0.0, 0.5])])
    assert extremes.minimum == (-3.0, 0.1) and extremes.maximum == (2.5, 0.2)
    assert extremes.peak == -3.0
    positive = run(ExtremesTracker(), [state(0, 0.0, [0.0]), state(1, 0.1, [4.0])])
    assert positive.peak == 4.0 and positive.minimum == (0.0, 0.0)


def test_progress_reports_fractions_from_zero_to_one():
    seen = []
    progress = ProgressTracker(seen.append, end_time=2.0, interval=0.25)
    run(progress, [state(k, t, [0.0]) for k, t in enumerate([0.0, 0.1, 0.6, 0.7, 1.2, 2.4])])
    assert seen[0] == 0.0 and seen[-1] == 1.0
    assert seen == sorted(seen)
    assert seen[1:-1] == pytest.approx([0.05, 0.3, 0.6, 1.0])
