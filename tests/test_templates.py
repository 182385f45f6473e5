"""Nearest-template matching inside the network (training/templates.py): the warping distance
against known answers and a plain table, the blend's arithmetic, and isolated takes trained
with templates end to end (the exported model, the runtime's features)."""


import numpy as np
import pytest
import torch

from hmi.recognition.dataset import GestureDataset, Recording, Take
from hmi.recognition.features import TEMPLATE_POINTS, default_spec, window_features
from training.templates import TemplateBlend, dtw, resampling_matrix, warping_tables


def _dtw(a, b):
    """(C, P) and (C, Q): the textbook table, a cell at a time."""
    p, q = a.shape[1], b.shape[1]
    table = np.full((p + 1, q + 1), np.inf)
    table[0, 0] = 0.0
    for i in range(1, p + 1):
        for j in range(1, q + 1):
            cost = float(((a[:, i - 1] - b[:, j - 1]) ** 2).sum())
            table[i, j] = cost + min(table[i - 1, j - 1], table[i - 1, j], table[i, j - 1])
    return table[p, q]


def _torch_dtw(x, templates):
    tables = {k: torch.from_numpy(v) for k, v in warping_tables(x.shape[-1]).items()}
    return dtw(torch.tensor(x, dtype=torch.float32), torch.tensor(templates, dtype=torch.float32), tables).numpy()


def test_warping_distance_known_answers_and_a_plain_table():
    # a pause in one of two equal paths costs nothing; a constant offset costs each diagonal step
    ramp, paused = np.array([[0, 1, 2, 3.0]]), np.array([[0, 1, 1, 3.0]])
    assert _dtw(np.array([[0, 1, 1, 2.0]]), np.array([[0, 1, 2, 2.0]])) == 0.0
    d = _torch_dtw(np.array([[[0, 1, 1, 2.0]], [[0, 0, 0, 0.0]]]), np.array([[[0, 1, 2, 2.0]], [[1, 1, 1, 1.0]]]))
    assert d[0, 0] == pytest.approx(0.0) and d[1, 1] == pytest.approx(4.0)  # the diagonal: 4 x 1
    assert _torch_dtw(ramp[None], paused[None])[0, 0] == pytest.approx(_dtw(ramp, paused)) == pytest.approx(1.0)
    rng = np.random.default_rng(5)
    x, t = rng.normal(size=(3, 2, 9)), rng.normal(size=(4, 2, 9))
    got = _torch_dtw(x, t)
    want = np.array([[_dtw(a, b) for b in t] for a in x])
    assert np.allclose(got, want, rtol=1e-4)


def test_resampling_matrix_keeps_the_ends_and_a_straight_line():
    m = resampling_matrix(64, TEMPLATE_POINTS)
    line = np.linspace(3.0, 7.0, 64)
    assert np.allclose(line @ m, np.linspace(3.0, 7.0, TEMPLATE_POINTS), atol=1e-5)


class _Fixed(torch.nn.Module):
    """An 'ensemble' that always says the same probabilities (the blend's arithmetic alone)."""

    def __init__(self, p):
        super().__init__()
        self.register_buffer("p", torch.tensor([p], dtype=torch.float32))
        self.members = []

    def forward(self, x):
        return self.p.expand(len(x), -1)


def test_the_blend_gives_a_templates_gesture_its_share_and_rest_only_the_cnns():
    rng = np.random.default_rng(2)
    whole = rng.normal(size=(2, 3, 64)).astype(np.float32)  # one template for gesture 0, one for 1
    cnn = [0.1, 0.5, 0.4]  # gestures 0 and 1, then rest
    blend = TemplateBlend(_Fixed(cnn), 1, whole, [0, 1], 3, weight=0.5, tau=0.2).eval()
    x = torch.from_numpy(np.concatenate([np.zeros((2, 1, 64), np.float32), whole], axis=1))
    with torch.no_grad():
        out = blend(x).numpy()
    assert np.allclose(out.sum(1), 1.0) and np.allclose(out[:, 2], 0.5 * 0.4)  # no template speaks for rest
    # each window is its own template: the templates' share goes to that gesture
    assert out[0, 0] == pytest.approx(0.5 * 0.1 + 0.5, abs=1e-4)
    assert out[1, 1] == pytest.approx(0.5 * 0.5 + 0.5, abs=1e-4)
    # a template's amplitude or offset does not matter (z-normalised), its shape does
    scaled = torch.from_numpy(np.concatenate([np.zeros((1, 1, 64), np.float32), 3 * whole[:1] + 2], axis=1))
    with torch.no_grad():
        assert blend(scaled).numpy()[0, 0] == pytest.approx(out[0, 0], abs=1e-4)


def test_the_whole_windows_random_convolution_members_take_their_share_of_it_and_none_of_rest():
    rng = np.random.default_rng(2)
    whole = rng.normal(size=(2, 3, 64)).astype(np.float32)
    cnn, rockets = [0.1, 0.5, 0.4], _Fixed([0.2, 0.8, 0.0])
    rockets.n_members = 2
    blend = TemplateBlend(_Fixed(cnn), 1, whole, [0, 1], 3, weight=0.5, tau=0.2, rockets=rockets,
                          rocket_share=0.5).eval()
    x = torch.from_numpy(np.concatenate([np.zeros((2, 1, 64), np.float32), whole], axis=1))
    with torch.no_grad():
        out = blend(x).numpy()
    # half the CNN's; of the whole window's half, half the templates' (each window its own) and half the members'
    assert out[0] == pytest.approx([0.5 * 0.1 + 0.25 * 1.0 + 0.25 * 0.2, 0.5 * 0.5 + 0.25 * 0.8, 0.5 * 0.4], abs=1e-4)
    assert out[1] == pytest.approx([0.5 * 0.1 + 0.25 * 0.2, 0.5 * 0.5 + 0.25 + 0.25 * 0.8, 0.5 * 0.4], abs=1e-4)
    assert blend.card["rocket_members"] == 2 and blend.card["rocket_share"] == 0.5


def test_whole_window_members_are_fitted_on_the_takes_alone_and_leave_rest_to_the_cnn():
    from training.rocket import MergedMembers, WholeMembers
    from training.templates import whole_rockets
    from training.train import TrainSettings

    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 64, dtype=np.float32)
    # three gestures told apart by their tempo alone (what trimming and stretching a take hides)
    whole = np.stack([np.stack([np.sin(2 * np.pi * f * t + rng.uniform(0, 6)) + rng.normal(0, 0.1, 64),
                                rng.normal(0, 0.1, 64)]) for f in (2, 5, 9) for _ in range(3)]).astype(np.float32)
    y = np.repeat([0, 1, 2], 3)
    labels = ["fast", "medium", "slow", "rest"]
    settings = TrainSettings(seed=0, threads=1)
    rockets = whole_rockets(whole, y, labels, settings)
    assert isinstance(rockets, WholeMembers) and rockets.n_members == settings.whole_rockets + settings.whole_plain == 3
    assert isinstance(rockets.merged, MergedMembers) and rockets.n_plain == 1 and rockets.share == 0.5
    fresh = np.stack([np.stack([np.sin(2 * np.pi * f * t + 1.0) + rng.normal(0, 0.1, 64), rng.normal(0, 0.1, 64)])
                      for f in (2, 5, 9)]).astype(np.float32)
    with torch.no_grad():
        p = rockets(torch.from_numpy(fresh)).numpy()
    assert list(p.argmax(1)) == [0, 1, 2] and p[:, 3].max() < 0.05  # never trained on rest: none of it
    assert whole_rockets(whole, y, labels, TrainSettings(whole_rockets=0)) is None
    assert whole_rockets(whole[:3], y[:3], labels, settings) is None  # one gesture: nothing to tell apart


def test_takes_left_out_one_at_a_time_name_look_alike_gestures_and_skip_a_single_take():
    from training.templates import left_out, left_out_described, whole_rockets
    from training.train import TrainSettings

    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 64, dtype=np.float32)

    def takes(hz, n):
        return [np.stack([np.sin(2 * np.pi * hz * t + rng.uniform(0, 6)) + rng.normal(0, 0.1, 64),
                          rng.normal(0, 0.1, 64)]) for _ in range(n)]

    # "medium" and "also" are one movement under two names; "slow" is distinct; "once" has one take
    whole = np.stack(takes(2, 4) + takes(5, 4) + takes(5, 4) + takes(9, 1)).astype(np.float32)
    y = np.array([0] * 4 + [1] * 4 + [2] * 4 + [3])
    labels = ["slow", "medium", "also", "once", "rest"]
    rockets = whole_rockets(whole, y, labels, TrainSettings(seed=0, threads=1))
    said = left_out(rockets, y, labels)
    assert said["takes"] == 12  # the single take is not counted
    assert set(said["confused"]) <= {"medium", "also"} and said["confused"]  # only the look-alikes, and some
    assert all(set(row) <= {"medium", "also", "once"} for row in said["confused"].values())
    wrong = sum(n for row in said["confused"].values() for n in row.values())
    assert wrong >= 4 and said["named"] == 12 - wrong >= 4  # half the look-alikes' takes, none of the distinct one's
    assert f"named {12 - wrong} of 12 right" in left_out_described(said) and "look alike" in left_out_described(said)
    assert left_out(None, y, labels) is None
    assert left_out(rockets, np.array([0, 1, 2, 3]), labels) is None  # one take each: nothing to leave out


def _takes(rng, label, shape, n):
    """Isolated takes: a 2-s movement on the gyro (gaussian bumps of the given signs), 50 Hz."""
    t = np.arange(0, 2.0, 0.02)
    out = []
    for k in range(n):
        x = np.zeros((len(t), 6))
        for i, (centre, sign) in enumerate(shape):
            x[:, 3 + i % 3] += sign * 60 * np.exp(-0.5 * ((t - centre * rng.uniform(0.9, 1.1)) / 0.12) ** 2)
        x[:, 2] = 9.81
        x += rng.normal(0, 0.5, x.shape)
        out.append(Take(label, Recording(f"{label}/{k}.csv", t, x, CHANNELS)))
    return out


CHANNELS = ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps")


def test_isolated_takes_train_with_templates_the_runtime_feeds(tmp_path):
    from hmi.recognition.evaluation import evaluate_takes
    from hmi.recognition.onnx_model import GestureModel
    from training.export import export_model
    from training.train import TrainSettings, train_model

    rng = np.random.default_rng(0)
    shapes = {"up": [(0.6, 1), (1.2, -1)], "down": [(0.6, -1), (1.2, 1)], "twice": [(0.5, 1), (1.0, 1), (1.5, 1)]}
    train = [tk for lab, s in shapes.items() for tk in _takes(rng, lab, s, 4)]
    settings = TrainSettings(members=1, max_epochs=1, seed=1, threads=1)  # a CNN that has barely begun
    model, labels, spec, x, summary = train_model(GestureDataset("d", takes=train), default_spec(list(CHANNELS)),
                                                  settings)
    assert spec.whole and spec.fixed_s == 0  # isolated takes: trimmed windows, the whole beside
    assert spec.feature_names[-12:-6] == tuple(f"whole({c})" for c in spec.channels)
    assert spec.feature_names[-6:] == tuple(f"padded({c})" for c in spec.channels)  # the plain member's rows
    assert spec.padded_s == pytest.approx(max(tk.recording.t_s[-1] - tk.recording.t_s[0] for tk in train))
    assert isinstance(model, TemplateBlend) and model.templates.shape == (9, 6, TEMPLATE_POINTS)  # 3 a gesture
    assert model.rockets is not None and model.rockets.n_members == 3 and model.rocket_share == pytest.approx(2 / 3)
    out = tmp_path / "m.onnx"
    export_model(model, labels, spec, x, summary, str(out), settings)
    gm = GestureModel(str(out))
    assert gm.spec.whole and gm.contract["templates"]["count"] == 9 and gm.contract["templates"]["per_gesture"] == 3
    assert gm.contract["templates"]["rocket_members"] == 3
    card = (tmp_path / "m.md").read_text()
    assert "blended with 9 of the takes as templates" in card
    assert "and 3 random-convolution members on the whole window (0.67 of its share; 1 of them fitted as" in card
    said = summary["left_out"]  # 4 takes of each of 3 gestures, each left out in turn
    wrong = sum(n for row in said["confused"].values() for n in row.values())
    assert said["takes"] == 12 and said["named"] == 12 - wrong
    # three distinct gestures: each part names them all, the thirds stay
    assert (f"1 of them fitted as MiniRocket is, on the takes as recorded over {spec.padded_s:.2g} s, zeros after a "
            "shorter one (how long it lasts kept) with a ridge head, 0.5 of the members' say), shares weighed "
            "for this person by how each part named the 12 gesture takes left out one at a time (templates ") in card
    assert ("- each gesture take left out in turn: the model's MiniRocket-style part, refitted without it, "
            f"named {said['named']} of 12") in card
    # the runtime's features of a take are what training saw; the exported model scores new takes
    take = train[5].recording
    assert np.allclose(window_features(take.x[:, [CHANNELS.index(c) for c in spec.channels]], gm.spec), x[5])
    # no templates asked for: the CNN alone, and no whole-window channels
    alone = TrainSettings(members=1, max_epochs=1, seed=1, threads=1, template_weight=0.0)
    cnn, cnn_labels, plain, cnn_x, cnn_summary = train_model(GestureDataset("d", takes=train),
                                                             default_spec(list(CHANNELS)), alone)
    assert not plain.whole and len(plain.feature_names) == len(spec.feature_names) - 12 and not plain.padded_s
    export_model(cnn, cnn_labels, plain, cnn_x, cnn_summary, str(tmp_path / "cnn.onnx"), alone)
    # new takes: the exported templates carry what the barely trained CNN alone does not
    test = GestureDataset("t", takes=[tk for lab, s in shapes.items() for tk in _takes(rng, lab, s, 5)])
    blended = evaluate_takes(gm, test)["accuracy"]
    assert blended >= 0.9 and blended > evaluate_takes(GestureModel(str(tmp_path / "cnn.onnx")), test)["accuracy"]


def test_pieces_the_judge_takes_for_their_own_gesture_are_left_out_of_the_null_class_and_counted():
    from training.examples import null_examples

    rng = np.random.default_rng(3)
    spec = default_spec(list(CHANNELS))
    raw = [(tk.label, tk.recording.x) for lab in ("steady", "flick") for tk in _takes(rng, lab, [(1.0, 1)], 3)]
    seen = []

    def judge(features, of):
        seen.append((len(features), list(of)))
        return np.array([lab == "steady" for lab in of])

    def draw(judge):
        return null_examples(raw, spec, np.random.default_rng(7), 2.0, judge)

    everything, none_left_out = draw(None)
    kept, left_out = draw(judge)
    assert none_left_out == {}
    assert len(seen) == 1 and seen[0][0] == len(seen[0][1]) == len(everything) - 1  # every piece once, stillness not
    steady = seen[0][1].count("steady")
    assert steady > 0 and left_out == {"steady": steady}
    assert len(kept) == len(everything) - steady
    assert np.allclose(kept[-1], everything[-1])  # the stillness is always there


def test_a_steady_movements_pieces_are_not_taught_as_no_gesture_and_the_card_says_so(tmp_path):
    from training.export import export_model
    from training.templates import own_pieces
    from training.train import TrainSettings, train_model

    rng = np.random.default_rng(1)
    t = np.arange(0, 3.0, 0.02)

    def tremor(label, axis, hz, n):  # a steady oscillation about one axis, its every part alike
        out = []
        for k in range(n):
            x = rng.normal(0, 0.5, (len(t), 6))
            x[:, 2] += 9.81
            x[:, 3 + axis] += 40 * np.sin(2 * np.pi * hz * t + rng.uniform(0, 6))
            out.append(Take(label, Recording(f"{label}/{k}.csv", t, x, CHANNELS)))
        return out

    takes = tremor("roll", 0, 3.0, 3) + tremor("pitch", 1, 3.0, 3) + tremor("yaw", 2, 3.0, 3)
    data = GestureDataset("d", takes=takes)
    settings = TrainSettings(members=1, max_epochs=1, seed=0, threads=1)
    model, labels, spec, x, summary = train_model(data, default_spec(list(CHANNELS)), settings)
    left_out = summary["pieces_as_gesture"]
    pieces = int(settings.null_per_gesture * len(takes))  # every piece of a 3-s take is long enough
    assert sum(left_out.values()) > pieces / 2 and set(left_out) <= {"roll", "pitch", "yaw"}
    assert summary["null_examples"] == pieces - sum(left_out.values()) + 1  # and the stillness
    export_model(model, labels, spec, x, summary, str(tmp_path / "m.onnx"), settings)
    card = (tmp_path / "m.md").read_text()
    named = ", ".join(f"{lab} {n}" for lab, n in left_out.items())
    assert ("not used as 'no gesture': pieces of takes that the whole-window members took for the gesture "
            f"itself ({named})") in card
    # a share over 1 (or of 1: a saturated softmax gives exactly 1) keeps every piece; no members, no judge
    for share in (1.0, 1.01):
        keep_all = TrainSettings(members=1, max_epochs=1, seed=0, threads=1, own_piece_share=share)
        _, _, _, _, every = train_model(data, default_spec(list(CHANNELS)), keep_all)
        assert every["pieces_as_gesture"] == {} and every["null_examples"] == pieces + 1
    assert own_pieces(None, labels, 3, 0.5) is None


def test_the_whole_windows_choice_takes_its_share_of_the_cnns_gesture_say_and_never_of_rest():
    rng = np.random.default_rng(2)
    whole = rng.normal(size=(2, 3, 64)).astype(np.float32)  # each window its own template: the whole says its gesture
    x = torch.from_numpy(np.concatenate([np.zeros((2, 1, 64), np.float32), whole], axis=1))
    for cnn, want in (([0.1, 0.5, 0.4], [0.5 * 0.1 + 0.5 + 0.5 * (0.5 * 0.6 - 0.5 * 0.1), 0.5 * 0.5 * 0.5, 0.5 * 0.4]),
                      ([0.0, 0.0, 1.0], [0.5, 0.0, 0.5])):  # the CNN sure of rest: the whole window alone gives 0.5
        blend = TemplateBlend(_Fixed(cnn), 1, whole, [0, 1], 3, weight=0.5, tau=0.2, identity=0.5, rest=2).eval()
        with torch.no_grad():
            out = blend(x).numpy()
        assert out[0] == pytest.approx(want, abs=1e-4) and np.allclose(out.sum(1), 1.0, atol=1e-5)
        assert out[1, 2] == pytest.approx(0.5 * cnn[2], abs=1e-6)  # rest is the CNN's alone, whatever the whole says
    plain = TemplateBlend(_Fixed([0.1, 0.5, 0.4]), 1, whole, [0, 1], 3, weight=0.5, tau=0.2).eval()
    with torch.no_grad():
        assert plain(x).numpy()[0] == pytest.approx([0.5 * 0.1 + 0.5, 0.25, 0.2], abs=1e-4)  # none asked: as before


def test_the_whole_windows_parts_are_weighed_for_the_person_by_how_they_name_the_takes_left_out():
    """Two gestures that are one movement at two sizes: the templates (each window z-normalised)
    cannot tell them apart, the members (one scale for all the takes) can; the templates' share
    shrinks for such a person, and stays as set for one take each or with the weighing off."""
    from dataclasses import replace

    from training.templates import whole_rockets, with_templates
    from training.train import TrainSettings

    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 64, dtype=np.float32)

    def takes(hz, size, n):
        return [np.stack([size * np.sin(2 * np.pi * hz * t + rng.uniform(0, 0.5)) + rng.normal(0, 0.05, 64),
                          rng.normal(0, 0.05, 64)]) for _ in range(n)]

    whole = np.stack(takes(5, 1.0, 4) + takes(5, 3.0, 4) + takes(2, 1.0, 4)).astype(np.float32)
    y = np.repeat([0, 1, 2], 4)
    labels = ["small", "big", "slow", "rest"]
    settings = TrainSettings(seed=0, threads=1)

    def blend(whole, y, settings):  # no CNN channels: the rows are the whole windows alone
        rockets = whole_rockets(whole, y, labels, settings)
        return with_templates(torch.nn.Identity(), whole, y, len(y), 0, labels, settings, rockets)

    weighed = blend(whole, y, settings)
    named = weighed.card["left_out_named"]
    assert weighed.card["left_out_takes"] == 12 and set(named) == {"templates", "augmented", "plain"}
    assert named["templates"] <= 0.75 and min(named["augmented"], named["plain"]) >= 0.9
    assert weighed.rocket_share > 0.9 and weighed.card["rocket_share"] == weighed.rocket_share
    assert 0 < weighed.rockets.share < 1
    off = blend(whole, y, replace(settings, part_weight_per_left_out=0.0))
    assert off.rocket_share == pytest.approx(2 / 3) and off.rockets.share == 0.5 and "left_out_named" not in off.card
    once = blend(whole[::4], y[::4], settings)  # one take each: nothing to leave out
    assert once.rocket_share == pytest.approx(2 / 3) and "left_out_named" not in once.card


def test_the_padded_rows_keep_how_long_a_take_lasts_zeros_after_a_shorter_one_and_a_longer_one_cut():
    from hmi.recognition.features import FeatureSpec, window_features

    spec = FeatureSpec(("a",), rate_hz=10.0, length=8, whole=True, padded_s=0.8)
    assert spec.feature_names == ("a", "whole(a)", "padded(a)")
    assert FeatureSpec.from_dict(spec.to_dict()) == spec  # on the model card, read back by the runtime
    short = window_features(np.arange(1.0, 5.0)[:, None], spec)  # 0.4 s of the 0.8
    assert np.allclose(short[2], [1, 2, 3, 4, 0, 0, 0, 0])  # as recorded, zeros after
    assert np.allclose(short[1], np.interp(np.linspace(0, 3, 8), np.arange(4), [1, 2, 3, 4]))  # whole: stretched
    long = window_features(np.arange(1.0, 13.0)[:, None], spec)
    assert np.allclose(long[2], np.arange(1.0, 9.0))  # the first 0.8 s, the rest cut
    assert window_features(np.arange(1.0, 5.0)[:, None], FeatureSpec(("a",), length=8, whole=True)).shape == (2, 8)


def test_the_member_fitted_as_minirocket_is_reads_the_padded_rows_and_tells_gestures_apart_by_duration():
    from training.rocket import WholeMembers
    from training.templates import whole_rockets
    from training.train import TrainSettings

    rng = np.random.default_rng(5)
    n = 64
    t = np.linspace(0, 1, n, dtype=np.float32)

    def take(share):  # one stroke, lasting ``share`` of the span: its whole window the same shape for both
        padded = np.zeros(n, dtype=np.float32)
        m = int(share * n)
        padded[:m] = np.sin(np.pi * np.linspace(0, 1, m))
        return np.stack([np.sin(np.pi * t) + rng.normal(0, 0.05, n), padded + rng.normal(0, 0.05, n)])

    whole = np.stack([take(s) for s in (0.3, 0.8) for _ in range(3)]).astype(np.float32)
    y = np.repeat([0, 1], 3)
    labels = ["quick", "slow", "rest"]
    rockets = whole_rockets(whole, y, labels, TrainSettings(seed=0, threads=1), n_whole=1)
    assert isinstance(rockets, WholeMembers) and rockets.split == 1
    fresh = torch.from_numpy(np.stack([take(s) for s in (0.3, 0.8, 0.3, 0.8)]).astype(np.float32))
    with torch.no_grad():
        plain = torch.softmax(rockets.plain[0](fresh[:, 1:]), -1).numpy()
        whole_too = rockets(fresh).numpy()  # each part given its own rows
    assert list(plain.argmax(1)) == [0, 1, 0, 1]  # the duration, read from the padded row
    assert rockets.merged.chosen.shape[-1] == 1 and rockets.plain[0].mean.numel() == 1  # one row each
    assert whole_too.shape == (4, 3) and np.allclose(whole_too.sum(1), 1, atol=1e-5)
