"""The controller's lockstep synchronisation and statistics, without ROS (core.lockstep)."""

from dataclasses import fields

import pytest

from sma_laguerre_control.core.control import LawStatus
from sma_laguerre_control.core.lockstep import (
    AWAITING_REFERENCE, AWAITING_WEIGHTS, COUNTED, LawStatistics, LockstepSync)
from sma_laguerre_control.core.loop import (
    AT_TICK, HOLD, LoopSettings, make_identifier, make_law, make_model, profile, RETUNABLE)

DT = 1e-3


def stamp(k):
    """Return the stamp of sample k, s."""
    return k * DT


def test_a_sample_is_ready_once_its_weights_arrive():
    sync = LockstepSync(DT)
    assert not sync.ready() and sync.pending is None
    sync.hold(stamp(1), AT_TICK, 1e-3)
    assert not sync.ready() and sync.missing() == (AWAITING_WEIGHTS,)
    sync.weights_arrived(stamp(1))
    assert sync.ready() and sync.missing() == ()
    assert sync.take() == (stamp(1), AT_TICK, 1e-3)
    assert sync.pending is None and not sync.ready()


def test_weights_of_another_sample_do_not_release_it():
    sync = LockstepSync(DT)
    sync.weights_arrived(stamp(0))  # the previous sample's
    sync.hold(stamp(1), AT_TICK, 0.0)
    assert not sync.ready()
    sync.weights_arrived(stamp(2))  # a later sample's: still not this one's
    assert not sync.ready() and sync.missing() == (AWAITING_WEIGHTS,)
    sync.weights_arrived(stamp(1))
    assert sync.ready()


def test_weights_arriving_before_their_sample_release_it_at_once():
    sync = LockstepSync(DT)
    sync.weights_arrived(stamp(3))
    sync.hold(stamp(3), HOLD, 0.0)
    assert sync.ready()


def test_a_sample_waits_for_both_its_weights_and_its_stamped_reference():
    sync = LockstepSync(DT)
    sync.stamped = True  # a reference_generator is in the graph from sample 0
    sync.hold(stamp(0), AT_TICK, 0.0)
    assert sync.missing() == (AWAITING_WEIGHTS, AWAITING_REFERENCE)
    sync.weights_arrived(stamp(0))
    assert not sync.ready() and sync.missing() == (AWAITING_REFERENCE,)
    sync.add_reference(stamp(0), 2e-3)
    assert sync.ready() and sync.missing() == ()
    held = sync.take()
    assert sync.reference_at(held[0], 0.0) == 2e-3


def test_the_reference_may_arrive_first_and_the_weights_last():
    sync = LockstepSync(DT)
    sync.add_reference(stamp(0), 1e-3)
    sync.hold(stamp(0), AT_TICK, 0.0)
    assert sync.missing() == (AWAITING_WEIGHTS,)
    sync.weights_arrived(stamp(0))
    assert sync.ready()


def test_a_reference_stamped_within_half_a_period_is_for_that_sample():
    sync = LockstepSync(DT)
    sync.add_reference(stamp(5) - 0.4 * DT, 1e-3)
    sync.weights_arrived(stamp(5))
    sync.hold(stamp(5), AT_TICK, 0.0)
    assert sync.ready()
    assert sync.reference_at(sync.take()[0], 0.0) == 1e-3
    sync.add_reference(stamp(6) - 0.6 * DT, 2e-3)  # nearer sample 5: not sample 6's
    sync.weights_arrived(stamp(6))
    sync.hold(stamp(6), AT_TICK, 0.0)
    assert not sync.ready() and sync.missing() == (AWAITING_REFERENCE,)


def test_references_arriving_before_their_sample_wait_for_it():
    sync = LockstepSync(DT)
    for k, value in ((1, 1e-3), (2, 2e-3), (3, 3e-3)):  # ahead of the samples
        sync.add_reference(stamp(k), value)
    assert sync.latest_reference == stamp(3)
    assert sync.reference_at(stamp(0), 0.5e-3) == 0.5e-3  # none yet for sample 0
    assert sync.reference_at(stamp(1), 0.5e-3) == 1e-3
    assert sync.reference_at(stamp(1), 1e-3) == 1e-3  # taken: the one in force is kept
    assert sync.reference_at(stamp(3), 1e-3) == 3e-3  # 2 and 3 together: the latest wins
    assert sync.reference_at(stamp(4), 3e-3) == 3e-3


def test_a_reference_arriving_after_its_sample_is_in_force_from_the_next_one_taken():
    # A sample answered without waiting (a stale one) keeps the reference in force; the
    # reference stamped for it, arriving later, is put in force at the next sample taken.
    sync = LockstepSync(DT)
    sync.hold(stamp(1), AT_TICK, 0.0)
    sync.weights_arrived(stamp(1))
    assert sync.ready()  # no stamped reference yet: the weights suffice
    assert sync.reference_at(sync.take()[0], 0.0) == 0.0
    sync.add_reference(stamp(1), 1e-3)
    assert sync.stamped
    sync.hold(stamp(2), AT_TICK, 0.0)
    sync.weights_arrived(stamp(2))
    assert not sync.ready()  # now each sample waits for its own
    sync.add_reference(stamp(2), 2e-3)
    assert sync.ready()
    assert sync.reference_at(sync.take()[0], 0.0) == 2e-3


def test_a_full_ring_drops_the_oldest_reference():
    sync = LockstepSync(DT, ring=4)  # holds 3
    for k in range(1, 6):
        sync.add_reference(stamp(k), k * 1e-3)
    # 1 and 2 were dropped: at sample 2 nothing is in force yet, then 3, 4, 5 in order.
    assert sync.reference_at(stamp(2), -1.0) == -1.0
    assert sync.reference_at(stamp(3), -1.0) == 3e-3
    assert sync.reference_at(stamp(5), -1.0) == 5e-3
    assert sync.reference_at(stamp(9), -1.0) == -1.0  # empty again
    sync.add_reference(stamp(10), 1e-2)  # the ring goes on round
    assert sync.reference_at(stamp(10), -1.0) == 1e-2


def test_without_stamped_references_the_reference_in_force_is_kept():
    sync = LockstepSync(DT)
    assert not sync.stamped
    assert sync.reference_at(stamp(7), 4e-3) == 4e-3


def test_a_repeated_stamp_is_the_sample_answered_and_a_held_one_is_held():
    sync = LockstepSync(DT)
    assert not sync.repeated(stamp(0)) and not sync.holds(stamp(0))
    sync.hold(stamp(0), AT_TICK, 0.0)
    assert sync.holds(stamp(0)) and not sync.holds(stamp(1)) and not sync.repeated(stamp(0))
    sync.weights_arrived(stamp(0))
    sync.take()
    assert sync.repeated(stamp(0)) and not sync.holds(stamp(0)) and sync.answered == stamp(0)
    sync.hold(stamp(1), AT_TICK, 0.0)  # a newer one held: the last answer is still stamp 0
    assert sync.repeated(stamp(0)) and not sync.repeated(stamp(1))


def test_a_newer_sample_replaces_a_stale_one_once_it_is_taken():
    # The node answers a held sample when a newer one arrives (stale weights), then holds it.
    sync = LockstepSync(DT)
    sync.hold(stamp(1), AT_TICK, 1.0)
    assert sync.take() == (stamp(1), AT_TICK, 1.0)  # taken without its weights
    sync.hold(stamp(2), HOLD, 2.0)
    sync.weights_arrived(stamp(1))  # late: for the sample answered already
    assert not sync.ready()
    sync.weights_arrived(stamp(2))
    assert sync.take() == (stamp(2), HOLD, 2.0)


def test_nothing_is_missing_and_nothing_can_be_taken_without_a_sample():
    sync = LockstepSync(DT)
    assert sync.missing() == ()
    with pytest.raises(RuntimeError):
        sync.take()


def test_counted_masks_are_ints_of_the_law_status_flags():
    assert all(type(mask) is int for mask in COUNTED)
    assert COUNTED == (int(LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH),
                       int(LawStatus.GUARDED), int(LawStatus.SIGN_VIOLATED),
                       int(LawStatus.INVALID))


def test_statistics_give_the_shares_of_each_window_and_start_anew():
    stats = LawStatistics()
    stats.count(LawStatus.OK, 1e-4)
    stats.count(LawStatus.SATURATED_HIGH, 3e-4)
    stats.count(LawStatus.SATURATED_LOW | LawStatus.GUARDED, 2e-4)
    stats.count(int(LawStatus.SIGN_VIOLATED | LawStatus.INVALID), 2e-4)
    window = stats.window()
    assert window.saturated == 2 / 4 and window.guarded == 1 / 4
    assert window.violated == 1 / 4 and window.invalid == 1 / 4
    assert window.latency_mean == pytest.approx(2e-4) and window.latency_max == 3e-4
    empty = stats.window()  # a new window: nothing counted since
    assert tuple(empty) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    stats.count(LawStatus.GUARDED, 5e-5)
    window = stats.window()
    assert window.guarded == 1.0 and window.saturated == 0.0 and window.latency_max == 5e-5
    assert stats.samples == 5  # the counters run on across windows


def test_statistics_counters_are_cumulative():
    stats = LawStatistics()
    assert (stats.samples, stats.stale_weights, stats.stale_references,
            stats.refused_references, stats.out_of_order) == (0, 0, 0, 0, 0)
    stats.stale_weights += 1
    stats.out_of_order += 2
    stats.window()
    assert stats.stale_weights == 1 and stats.out_of_order == 2


def test_retunable_names_loop_settings_fields_and_attributes_of_the_core_objects():
    names = {f.name for f in fields(LoopSettings)}
    assert set(RETUNABLE) <= names
    for algorithm in ('directional', 'exponential'):
        settings = profile('robust', algorithm=algorithm)
        model = make_model(settings, DT)
        objects = {'law': make_law(settings, model), 'identifier': make_identifier(settings, DT)}
        for name, (part, attribute) in RETUNABLE.items():
            target = objects[part]
            if name == 'dead_zone' and algorithm == 'exponential':
                assert not hasattr(target, attribute)  # DF-RLS only
                continue
            assert getattr(target, attribute) == getattr(settings, name), name
            setattr(target, attribute, getattr(target, attribute))  # may be set while running
