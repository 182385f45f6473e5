"""Spotting one gesture done again and again (the post-processing's re-arming), the gesture
durations a model carries for it, and the real-stream benchmarks' protocol (split, rest pieces,
scoring) on known answers."""

import os
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from hmi.errors import HmiError
from hmi.recognition.dataset import REST, GestureDataset, Recording, Stream, Take
from hmi.recognition.features import FeatureSpec
from hmi.recognition.postprocess import Hysteresis, PauseRearm, PostProcessor
from training.examples import label_durations

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import stream_protocol as sp  # noqa: E402


def repeated(period_s: float, n: int, hop_s: float = 0.1, low: float = 0.72, high: float = 0.95):
    """The probability of one label while it is done n times, one every period_s: it never falls
    to rest between performances (a window holds more than one), it only dips."""
    t = np.arange(0, period_s * n, hop_s)
    p = low + (high - low) * 0.5 * (1 - np.cos(2 * np.pi * t / period_s))
    return t, p


def run(post: PostProcessor, t, p):
    return [e for ti, pi in zip(t, p) if (e := post(float(ti), np.array([pi, 1 - pi])))]


def test_a_gesture_done_again_and_again_is_one_event_each_time_when_re_arming():
    t, p = repeated(2.0, 5)
    plain = PostProcessor(["nod", "rest"], {"nod": 0.5})
    assert len(run(plain, t, p)) == 1  # today's hysteresis: one long run, one event
    rearm = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.05, durations_s={"nod": 1.2})
    events = run(rearm, t, p)
    assert len(events) == 5
    assert np.allclose(np.diff([e.t_s for e in events[1:]]), 2.0, atol=0.15)  # one per performance


def test_re_arming_waits_for_the_gesture_to_be_done_and_needs_a_duration():
    t, p = repeated(1.0, 6)  # a wobble every second inside one 3-s gesture
    long_one = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.05, durations_s={"nod": 3.0})
    # 6 s of it: an event on the first rise at least 0.8 x 3 s after the last, none in between
    assert [round(e.t_s, 1) for e in run(long_one, t, p)] == [0.1, 3.2]
    unknown = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.05, durations_s={})
    assert len(run(unknown, t, p)) == 1


def test_a_dip_inside_one_performance_begins_the_cycle_again_so_its_second_half_does_not_re_arm():
    """A two-stroke gesture (2.5 s long, its probability dipping between its strokes), done every
    3 s, by a model without a rate channel (the dip rule): the dip inside a performance comes sooner
    than 0.8 of the gesture after its event, so the cycle begins again at its rise, and the next
    event is the next performance's rise (waiting out the 0.8 instead fired in the second stroke)."""
    t = np.round(np.arange(0, 9, 0.1), 1)
    phase = np.round(t % 3.0, 1)
    p = np.where(((phase >= 0.9) & (phase < 1.2)) | (phase >= 2.6), 0.75, 0.99)
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 2.5},
                         dip_in_log_odds=True)
    assert [round(e.t_s, 1) for e in run(post, t, p)] == [0.1, 3.0, 6.0]  # one a performance


def test_a_small_wobble_is_not_a_new_performance():
    h = Hysteresis(release=0.3, rearm_dip=0.1, durations_s={"nod": 0.5})
    from hmi.recognition.postprocess import Decision

    assert h(Decision(0.0, "nod", 0.9), {"nod": 0.9}) is not None
    trace = [0.88, 0.84, 0.86, 0.9, 0.85, 0.89, 0.91]  # never 0.1 below its peak
    assert all(h(Decision(0.1 * (k + 1), "nod", v), {"nod": v}) is None for k, v in enumerate(trace))


def test_the_model_contract_carries_re_arming_and_durations_to_the_chain():
    model = SimpleNamespace(labels=["nod", "rest"], thresholds={"nod": 0.5},
                            contract={"postprocess": {"rearm_dip": 0.05}, "durations_s": {"nod": 1.0}})
    post = PostProcessor.for_model(model)
    assert post.hysteresis.rearm_dip == 0.05 and post.hysteresis.durations_s == {"nod": 1.0}
    old = SimpleNamespace(labels=["nod", "rest"], thresholds={"nod": 0.7}, contract={})
    assert PostProcessor.for_model(old).hysteresis.rearm_dip == 0.0  # older models: as before


def test_a_confident_models_small_dips_re_arm_in_log_odds():
    # five performances of a model sure of them all along: 0.999 at each, 0.97 between (a dip of
    # 0.03 in probability, of 3.4 in log-odds)
    t, p = repeated(2.0, 5, low=0.97, high=0.999)
    in_probability = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.05, durations_s={"nod": 1.2})
    assert len(run(in_probability, t, p)) == 1
    in_log_odds = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                                dip_in_log_odds=True)
    events = run(in_log_odds, t, p)
    assert len(events) == 5
    assert np.allclose(np.diff([e.t_s for e in events[1:]]), 2.0, atol=0.15)
    # a wobble of 0.998 -> 0.997 (0.4 in log-odds; 0.7 is a factor of two in the odds) is not one
    t, p = repeated(2.0, 5, low=0.997, high=0.998)
    assert len(run(PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                                 dip_in_log_odds=True), t, p)) == 1


def test_after_a_re_arm_the_peak_is_the_new_performances_own():
    # a performance, a dip, a second one; then it stays at 0.999 and ticks up to 0.9996 (0.9 in
    # log-odds above 0.999, but no dip before it): two events, not three
    p = [0.999] * 5 + [0.97] * 5 + [0.999] * 15 + [0.9996] * 5
    t = np.arange(len(p)) * 0.1
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 0.5},
                         dip_in_log_odds=True)
    assert [round(e.t_s, 1) for e in run(post, t, np.array(p))] == [0.1, 1.0]


def test_the_contract_says_what_its_dip_is_measured_in():
    def model(post):
        return SimpleNamespace(labels=["nod", "rest"], thresholds={"nod": 0.5},
                               contract={"postprocess": post, "durations_s": {"nod": 1.0}})

    post = PostProcessor.for_model(model({"rearm_dip": 0.7, "rearm_dip_units": "log-odds"}))
    assert post.hysteresis.rearm_dip == 0.7 and post.hysteresis.dip_in_log_odds
    assert not PostProcessor.for_model(model({"rearm_dip": 0.05})).hysteresis.dip_in_log_odds  # as before
    with pytest.raises(HmiError, match="rearm_dip_units is 'percent'.*update wisp-hmi or train the model again"):
        PostProcessor.for_model(model({"rearm_dip": 5, "rearm_dip_units": "percent"}))


def performances(n: int, period_s: float = 2.0, moving_s: float = 1.2, hop_s: float = 0.1):
    """Motion of one gesture done n times, one every period_s: 10 (deg/s, say) while it moves, 0.5 in
    the pause; the probability stays at 0.99 all along (a window holds the last performance)."""
    t = np.arange(0, period_s * n, hop_s)
    motion = np.where((t % period_s) < moving_s, 10.0, 0.5)
    return t, np.full(len(t), 0.99), motion


def run_moving(post: PostProcessor, t, p, motion):
    return [e for ti, pi, mi in zip(t, p, motion) if (e := post(float(ti), np.array([pi, 1 - pi]), mi))]


PAUSE = PauseRearm(pause=0.4, move=0.6, after_s=0.7)


def test_a_pause_in_the_motion_re_arms_where_the_probability_never_dips():
    t, p, motion = performances(5)
    dip_only = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                             dip_in_log_odds=True)
    assert len(run_moving(dip_only, t, p, motion)) == 1  # no dip: the five are one event
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                         dip_in_log_odds=True, pause=PAUSE)
    events = [round(e.t_s, 1) for e in run_moving(post, t, p, motion)]
    # the first at once (two windows agree); each later one 0.7 s after its movement starts
    assert events == [0.1, 2.7, 4.7, 6.7, 8.7]
    # no motion known (a model without rate channels): the dip rule, as before
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                         dip_in_log_odds=True, pause=PAUSE)
    assert len(run(post, t, p)) == 1


def test_without_a_pause_or_a_new_movement_there_is_no_new_event():
    t, p, motion = performances(5)

    def events(p, motion):
        post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 1.2},
                             dip_in_log_odds=True, pause=PAUSE)
        return [round(e.t_s, 1) for e in run_moving(post, t, p, motion)]

    assert events(p, np.full(len(t), 10.0)) == [0.1]  # moving on and on: one gesture
    assert events(p, np.where(motion > 1, 10.0, 5.0)) == [0.1]  # slowing to half the peak is no pause
    # paused, then only twitches of 5 (under 0.6 of the peak): no new movement
    assert events(p, np.where(t < 1.2, 10.0, np.where(motion > 1, 5.0, 0.5))) == [0.1]
    # 0.7 s into the second movement the model is unsure (under the threshold from 2 s to 3 s):
    # that one's event waits until the label wins again
    assert events(np.where((t >= 2.0) & (t < 3.0), 0.45, 0.99), motion)[:2] == [0.1, 3.1]


def test_re_arming_on_a_pause_still_waits_for_the_gesture_to_be_done():
    t, p, motion = performances(4, period_s=1.0, moving_s=0.5)  # a movement every second
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 3.0},
                         dip_in_log_odds=True, pause=PAUSE)
    events = [e.t_s for e in run_moving(post, t, p, motion)]
    assert len(events) == 2 and events[1] - events[0] >= 0.8 * 3.0  # not one every second


def test_a_pause_inside_one_performance_begins_the_cycle_again_so_its_second_half_does_not_re_arm():
    """A two-stroke gesture (2.5 s long, a short dip between its strokes), done every 3 s: the dip
    comes sooner than 0.8 of the gesture after its event, so it is not the next performance; the
    cycle begins again there, and the next event waits for the pause and the movement that follow
    (waiting out the 0.8 instead fired a second event in the pause after the first performance)."""
    t = np.round(np.arange(0, 10, 0.1), 1)
    phase = np.round(t % 3.0, 1)
    motion = np.where((phase < 0.8) | ((phase >= 1.0) & (phase < 1.8)), 10.0, 0.5)
    post = PostProcessor(["nod", "rest"], {"nod": 0.5}, rearm_dip=0.7, durations_s={"nod": 2.5},
                         dip_in_log_odds=True, pause=PAUSE)
    events = [round(e.t_s, 1) for e in run_moving(post, t, np.full(len(t), 0.99), motion)]
    assert len(events) == 4 and events[0] == 0.1  # one a performance, each 0.7 s into it (a window's step)
    assert np.allclose(np.array(events[1:]) - [3.0, 6.0, 9.0], 0.75, atol=0.051)


def test_the_contract_carries_re_arming_on_a_pause():
    def model(post):
        return SimpleNamespace(labels=["nod", "rest"], thresholds={"nod": 0.5},
                               contract={"postprocess": post, "durations_s": {"nod": 1.0}})

    post = PostProcessor.for_model(model({"rearm_dip": 0.7, "rearm_pause": {"pause": 0.4, "move": 0.6,
                                                                            "after_s": 0.7}}))
    assert post.hysteresis.pause == PAUSE
    assert PostProcessor.for_model(model({"rearm_dip": 0.7})).hysteresis.pause is None  # older models
    with pytest.raises(HmiError, match="rearm_pause .* not \\{pause, move, after_s\\}: train the model again"):
        PostProcessor.for_model(model({"rearm_pause": {"pause": 0.4}}))
    with pytest.raises(HmiError, match="needs 0 < pause < move"):
        PostProcessor.for_model(model({"rearm_pause": {"pause": 0.6, "move": 0.4, "after_s": 0.7}}))


def test_a_long_gesture_that_wavers_is_one_event_and_its_next_performance_another():
    # a 5-s gesture whose probability falls below release for 0.5 s in its middle, then the
    # same gesture again 6 s after the first started
    one = [0.97] * 20 + [0.2] * 5 + [0.97] * 20 + [0.0] * 15
    p = np.array(one + one)
    t = np.arange(len(p)) * 0.1
    plain = PostProcessor(["book", "rest"], {"book": 0.5}, durations_s={"book": 5.0})
    assert [round(e.t_s, 1) for e in run(plain, t, p)] == [0.1, 2.6, 6.1, 8.6]  # two each
    gap = PostProcessor(["book", "rest"], {"book": 0.5}, durations_s={"book": 5.0}, same_gesture_gap=0.8)
    assert [round(e.t_s, 1) for e in run(gap, t, p)] == [0.1, 6.1]  # one each
    unknown = PostProcessor(["book", "rest"], {"book": 0.5}, durations_s={}, same_gesture_gap=0.8)
    assert len(run(unknown, t, p)) == 4  # no duration known: nothing dropped


def test_other_gestures_pass_the_gap_and_old_models_have_none():
    p = np.array([[0.97, 0.0, 0.03]] * 10 + [[0.0, 0.97, 0.03]] * 10)  # a, then b at once
    t = np.arange(len(p)) * 0.1
    post = PostProcessor(["a", "b", "rest"], {"a": 0.5, "b": 0.5}, refractory_s=0.0,
                         durations_s={"a": 5.0, "b": 5.0}, same_gesture_gap=0.8)
    assert [e.label for ti, pi in zip(t, p) if (e := post(float(ti), pi))] == ["a", "b"]
    old = SimpleNamespace(labels=["a", "rest"], thresholds={"a": 0.7}, contract={"postprocess": {}})
    assert PostProcessor.for_model(old).gap.fraction == 0.0


def _recording(name, x, rate=50.0, channels=("a", "b")):
    return Recording(name, np.arange(len(x)) / rate, x, channels)


def test_gesture_durations_come_from_stream_labels_and_from_the_movement_in_takes():
    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.01, (200, 2))  # 4 s, moving from 1.0 s to 2.5 s
    x[50:125] += np.sin(np.linspace(0, 3 * np.pi, 75))[:, None] * [1.0, 0.5]
    stream = Stream("s", _recording("s", rng.normal(0, 0.01, (500, 2))), [(1.0, 2.0, "tap"), (5.0, 6.5, "tap")])
    data = GestureDataset("d", takes=[Take("wave", _recording("w", x)), Take(REST, _recording("r", x * 0))],
                          streams=[stream])
    found = label_durations(data, FeatureSpec(("a", "b")))
    assert set(found) == {"wave", "tap"}
    assert found["tap"] == pytest.approx(1.25)
    assert found["wave"] == pytest.approx(1.5, abs=0.25)


def test_the_stream_protocol_splits_in_time_and_scores_as_hmi_evaluate_does():
    t = np.arange(0, 100, 0.05)
    truth = [(float(s), float(s) + 1.5, lab) for s, lab in zip(range(5, 95, 6), "abc" * 5)]
    st = Stream("x", Recording("x", t, np.zeros((len(t), 2)), ("a", "b")), truth)
    (split,) = sp.split_unit([st], 2)
    assert [g[2] for g in split.train] == list("abcabc")
    assert split.t_split == pytest.approx(truth[5][1] + 1.0)
    assert any(split.t_mid == g[0] for g in truth)  # the middle moved to a gesture's start
    val, rep = split.gestures("validation"), split.gestures("report")
    assert val and rep and set(val).isdisjoint(rep) and len(val) + len(rep) == len(truth) - 6
    hit = [sp.Detection(g[1] + 0.5, g[2]) for g in rep[:3]]  # within 1 s of the end
    late = [sp.Detection(rep[3][1] + 1.5, rep[3][2])]  # too late: a false trigger and a miss
    f1, false, null_min, in_null = sp.score([split], [hit + late], "report")
    p, r = 3 / 4, 3 / len(rep)
    assert f1 == pytest.approx(2 * p * r / (p + r)) and false == 1 and in_null == 1
    look_alike = [sp.Detection(rep[0][0] + 0.5, "a" if rep[0][2] != "a" else "b")]  # inside another gesture
    _, false, _, in_null = sp.score([split], [hit + late + look_alike], "report")
    assert (false, in_null) == (2, 1)  # one more false trigger, not in null movement
    assert null_min == pytest.approx(split.null_s("report") / 60)


def test_the_stream_protocol_takes_rest_from_pauses_of_a_second_or_more():
    t = np.arange(0, 30, 0.02)
    truth = [(2.0, 3.0, "a"), (3.5, 4.5, "a"), (8.0, 9.0, "b"), (20.0, 21.0, "a"), (25.0, 26.0, "b")]
    st = Stream("x", Recording("x", t, np.zeros((len(t), 2)), ("a", "b")), truth)
    takes = sp.training_takes(sp.split_unit([st], 1))
    gestures = [tk for tk in takes if tk.label != REST]
    assert [tk.label for tk in gestures] == ["a", "b"]
    rests = [tk.recording for tk in takes if tk.label == REST]
    assert rests and all(r.t_s[-1] >= sp.REST_MIN_S - 0.05 for r in rests)
    assert all(r.t_s[-1] <= sp.REST_PIECE_S + 0.05 for r in rests)
    # nothing from the 0.5-s pause between the first two, nor from the second "a" (not a training take)
    starts = [float(r.path.split("@")[1]) for r in rests]
    assert not any(2.9 < s < 4.4 for s in starts)


def test_repeats_are_decided_from_streams_where_a_gesture_follows_itself_within_a_window():
    from training.train import repeats_in

    rec = _recording("s", np.zeros((1000, 2)))
    apart = GestureDataset("d", streams=[Stream("s", rec, [(1.0, 2.0, "a"), (2.5, 3.5, "b"), (5.0, 6.0, "a")])])
    close = GestureDataset("d", streams=[Stream("s", rec, [(1.0, 2.0, "a"), (3.0, 4.0, "a")])])
    assert not repeats_in(apart, 3.0)  # "a" again 4 s later: hysteresis alone tells them apart
    assert repeats_in(close, 3.0)
    assert not repeats_in(GestureDataset("d", takes=[Take("a", rec)]), 3.0)  # takes say nothing


def test_channels_of_unknown_kind_lose_each_windows_mean_so_a_drifting_offset_does_not_move_them():
    from hmi.recognition.features import default_spec, window_features

    spec = default_spec(["hand_acc_x", "hand_gyro_x"])  # raw counts: no unit in the names
    assert spec.centre == spec.channels and not spec.integrate
    rng = np.random.default_rng(3)
    x = rng.normal(0, 1, (150, 2))
    drifted = x + [2000.0, -350.0]  # the same movement on another offset
    assert np.allclose(window_features(x, spec), window_features(drifted, spec), atol=1e-3)


def test_a_gesture_longer_than_the_window_is_also_given_as_the_windows_sliding_over_it():
    from dataclasses import replace

    from training.examples import sliding_crops, take_features

    spec = replace(FeatureSpec(("a", "b"), centre=("a", "b")), fixed_s=3.0, length=64)
    rate = spec.rate_hz
    crops = sliding_crops(np.zeros((int(7.5 * rate), 2)), spec, 0.5)
    assert len(crops) == 10 and all(len(c) == int(3 * rate) for c in crops)  # 3-s windows from 0 to 4.5 s
    assert sliding_crops(np.zeros((int(3.2 * rate), 2)), spec, 0.5) == []  # the window holds it whole
    assert sliding_crops(np.zeros((int(7.5 * rate), 2)), replace(spec, fixed_s=0.0), 0.5) == []  # trimmed takes

    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.01, (500, 2))  # 10 s at 50 Hz: a 6-s "stir" from 2 s, a 1-s "tap" at 8.5 s
    x[100:400] += np.sin(np.linspace(0, 12 * np.pi, 300))[:, None]
    x[425:475] += np.sin(np.linspace(0, 2 * np.pi, 50))[:, None]
    stream = Stream("s", _recording("s", x), [(2.0, 8.0, "stir"), (8.5, 9.5, "tap")])
    data = GestureDataset("d", streams=[stream])
    _, plain, _, _ = take_features(data, spec)
    _, cropped, _, _ = take_features(data, spec, crop_hop_s=0.5)
    extra = [y for y in cropped if y not in ("rest",)]
    assert plain.count("stir") == 1 and plain.count("tap") == 1
    assert extra.count("stir") == 1 + 8 and extra.count("tap") == 1  # 6.5 s of it: windows at 0-3.5 s
    take = Take("stir", _recording("t", np.vstack([np.zeros((100, 2)), x[100:400], np.zeros((100, 2))])))
    _, ys, _, _ = take_features(GestureDataset("d", takes=[take]), spec, crop_hop_s=0.5)
    assert 6 <= ys.count("stir") - 1 <= 9  # its 2 s of stillness either side give none (the whole take: 15)


def test_the_stream_protocol_gives_the_training_part_as_a_labelled_stream():
    t = np.arange(0, 100, 0.05)
    truth = [(float(s), float(s) + 1.5, lab) for s, lab in zip(range(5, 95, 6), "abc" * 5)]
    st = Stream("x", Recording("x", t, np.zeros((len(t), 2)), ("a", "b")), truth)
    splits = sp.split_unit([st], 2)
    (given,) = sp.training_data(splits, as_streams=True).streams
    assert given.events == splits[0].train  # the stream starts at 0: the times are the session's
    assert given.recording.t_s[-1] == pytest.approx(splits[0].t_split, abs=0.05)
    assert not sp.training_data(splits).streams  # by default: takes
    shuffled = Stream("y", st.recording, [truth[0], truth[3], truth[1]] + truth[4:])  # an "a" before the 1st "b"
    with pytest.raises(SystemExit, match="beyond the first k"):
        sp.training_data(sp.split_unit([shuffled], 1), as_streams=True)


def test_the_model_card_names_the_gestures_longer_than_the_window():
    from training.export import _long_gestures

    (line,) = _long_gestures({"book": 7.2, "smash": 2.2, "cut": 5.6, "chop": 2.3}, 3.0, 1.0)
    assert "book 7.2 s, cut 5.6 s, chop 2.3 s;" in line and "smash" not in line  # 2.2 + 0.8 fits 3 s
    assert "sliding over each performance, 1 s apart" in line
    assert "each performance's middle" in _long_gestures({"book": 7.2}, 3.0, 0.0)[0]
    assert _long_gestures({"nod": 1.2}, 3.5, 1.0) == [] and _long_gestures({"book": 7.2}, 0.0, 1.0) == []


REPEATS = {"rearm_dip": 0.7, "rearm_dip_units": "log-odds", "rearm_pause": {"pause": 0.4, "move": 0.6, "after_s": 0.7}}


def _recognizer(spec, post=REPEATS):
    from hmi.recognition.recognizer import StreamRecognizer

    model = SimpleNamespace(spec=spec, labels=["nod", "rest"], thresholds={"nod": 0.5}, window_s=spec.fixed_s,
                            hop_s=0.1, contract={"postprocess": post, "durations_s": {"nod": 1.0}},
                            predict=lambda feats: np.tile([0.1, 0.9], (len(feats), 1)))
    return StreamRecognizer(model, list(spec.channels), "a test stream")


def test_each_window_carries_its_motion_the_mean_rate_of_its_last_fifth_of_a_second():
    t = np.arange(0, 8.0, 0.02)
    moving = (t >= 4.0) & (t < 5.0)
    gyro = np.where(moving, 30.0, 0.0)
    x = np.column_stack([gyro, np.full(len(t), 9.8)])
    spec = FeatureSpec(("gyro_x_dps", "acc_z_mps2"), rate_hz=20.0, length=60, integrate=("gyro_x_dps",),
                       fixed_s=3.0)
    rec = _recognizer(spec)
    rec.process(t, x)
    motion = dict(zip(np.round(rec.window_times, 1), rec.motions))
    assert motion[3.5] == pytest.approx(0.0) and motion[4.6] == pytest.approx(30.0)
    assert motion[6.0] == pytest.approx(0.0)
    # a rate whose zero is unknown (raw counts, centred): measured from the window's median
    counts = np.column_stack([2048.0 + gyro, np.full(len(t), 9.8)])
    rec = _recognizer(FeatureSpec(("gyro_x", "acc_z"), rate_hz=20.0, length=60, integrate=("gyro_x",),
                                  centre=("gyro_x", "acc_z"), fixed_s=3.0))
    rec.process(t, counts)
    motion = dict(zip(np.round(rec.window_times, 1), rec.motions))
    assert motion[3.5] == pytest.approx(0.0) and motion[4.6] == pytest.approx(30.0)
    # no rate channel: no motion, and re-arming keeps to the dip
    rec = _recognizer(FeatureSpec(("acc_z_mps2",), rate_hz=20.0, length=60, fixed_s=3.0))
    rec.process(t, x[:, 1:])
    assert rec.motions and set(rec.motions) == {None}
    # a chain that does not re-arm on a pause (no repeats, or an older model): none measured
    for post in ({"rearm_dip": 0.0}, {"rearm_dip": 0.7, "rearm_dip_units": "log-odds"}):
        rec = _recognizer(spec, post)
        rec.process(t, x)
        assert rec.motions and set(rec.motions) == {None}
