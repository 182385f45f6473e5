"""The random-convolution member (training/rocket.py): MiniRocket's kernels, the soft PPV
pooling against a plain computation, a head that learns, the same optimum whatever the head's
start, and parity between torch and onnxruntime."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from training.model import Ensemble
from training.rocket import KERNELS, MergedMembers, RocketMember, fit_rocket_members

SETTINGS = SimpleNamespace(members=0, max_epochs=1, rocket_members=1, rocket_draws=2, rocket_steps=100,
                           rocket_decay=0.01, rocket_biases=4, rocket_step=0.02, rocket_label_smoothing=0.0,
                           seed=3)


def test_kernels_are_minirockets_84_that_sum_to_zero():
    assert KERNELS.shape == (84, 9)
    assert len({tuple(k) for k in KERNELS}) == 84
    assert np.all(KERNELS.sum(1) == 0) and np.all((KERNELS == 2).sum(1) == 3)


def test_ppv_is_the_share_of_time_each_output_is_over_each_bias():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 3, 40)).astype(np.float32)
    net = RocketMember(3, 2, np.zeros(3), np.ones(3), 40, rng, biases_per_kernel=2, step=1e-4)
    net.fit_biases(x, rng)
    with torch.no_grad():
        outs = [o.numpy() for o in net._outputs(torch.from_numpy(x))]
        got = net.ppv(torch.from_numpy(x)).numpy()
    hard = np.concatenate([(o[:, :, None, :] > net.level[i].numpy()[None]).mean(-1).reshape(len(x), -1)
                           for i, o in enumerate(outs)], axis=1)
    assert got.shape == (5, len(net.dilations) * 84 * 2)
    assert np.all((got >= 0) & (got <= 1))
    assert np.abs(got - hard).max() < 0.03  # a steep step: the hard share, but for a value at a bias
    # a kernel sums to zero: an offset on every channel changes only the padded ends (the outputs
    # are in units of each kernel's step width, 1e-4 of their spread here: compared relatively)
    with torch.no_grad():
        shifted = net._outputs(torch.from_numpy(x + 5.0))[0].numpy()
    inner = slice(4 * net.dilations[0], 40 - 4 * net.dilations[0])
    assert np.abs(shifted[..., inner] - outs[0][..., inner]).max() < 1e-5 * np.abs(outs[0]).max()
    assert np.abs(shifted - outs[0]).max() > 1e-3 * np.abs(outs[0]).max()  # at the ends it does


def test_a_kernels_dense_weights_are_its_taps_on_the_sum_of_its_channels():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(3, 5, 40)).astype(np.float32)
    net = RocketMember(5, 2, np.zeros(5), np.ones(5), 40, rng, biases_per_kernel=2)
    net.fit_biases(x, rng)
    with torch.no_grad():
        outs = [o.numpy() for o in net._outputs(torch.from_numpy(x))]
    counts = []
    for i, d in enumerate(net.dilations):
        weight = net.weights(i).numpy()  # (84, 5, 9): the kernel's taps / its width, on its channels
        for k in (0, 41, 83):
            used = np.flatnonzero(np.abs(weight[k]).sum(1) > 0)
            counts.append(len(used))
            width = KERNELS[k][0] / weight[k, used[0], 0]
            assert np.allclose(weight[k, used] * width, KERNELS[k], atol=1e-5)  # one width for all its channels
            summed = x[0, used].sum(0)
            padded = np.pad(summed, 4 * d)
            plain = np.array([sum(KERNELS[k][t] * padded[j + t * d] for t in range(9)) for j in range(40)])
            assert np.allclose(outs[i][0, k] * width, plain, rtol=1e-4, atol=1e-3)
    assert 1 <= min(counts) and max(counts) <= 5 and len(set(counts)) > 1  # a random few channels each


def _shapes(rng, n):
    """Two movements and rest: a burst of a sine, a ramp up and down, and noise."""
    t = np.linspace(0, 1, 48)
    xs, ys = [], []
    for i in range(n):
        label = i % 3
        x = rng.normal(0, 0.2, (2, 48))
        at = rng.uniform(0.3, 0.7)
        if label == 0:
            x[0] += np.sin(2 * np.pi * 6 * t) * np.exp(-((t - at) / 0.1) ** 2)
        elif label == 1:
            x[1] += np.clip(1 - np.abs(t - at) / 0.15, 0, None) * 2
        xs.append(x)
        ys.append(label)
    return np.stack(xs).astype(np.float32), np.array(ys)


def _fit(seed_offset=0, torch_seed=None, **changes):
    rng = np.random.default_rng(1)
    x, y = _shapes(rng, 60)

    def draw(member_rng):
        return x + member_rng.normal(0, 0.05, x.shape).astype(np.float32), y

    if torch_seed is not None:  # another start for the head
        original = torch.manual_seed
        torch.manual_seed = lambda s: original(torch_seed)
    try:
        settings = SimpleNamespace(**{**vars(SETTINGS), "members": seed_offset, **changes})  # members before it
        members, history = fit_rocket_members(x, y, ["a", "b", "rest"], x.mean((0, 2)), x.std((0, 2)),
                                              draw, settings)
    finally:
        if torch_seed is not None:
            torch.manual_seed = original
    return members[0], history[0]


def test_a_member_learns_new_examples_and_its_head_has_one_optimum():
    net, history = _fit()
    assert history["kind"] == "rocket" and history["features"] == len(net.dilations) * 84 * 4
    x, y = _shapes(np.random.default_rng(7), 90)
    with torch.no_grad():
        accuracy = (net(torch.from_numpy(x)).argmax(1).numpy() == y).mean()
    assert accuracy >= 0.95
    other, _ = _fit(torch_seed=12345)  # the same kernels, another start for the head
    assert torch.allclose(net.head.weight, other.head.weight, atol=2e-3)
    third, _ = _fit(seed_offset=1)  # another member: other channels and biases
    assert not torch.equal(net.level, third.level)


def test_a_head_without_label_smoothing_is_surer_and_a_model_of_members_alone_asks_for_more():
    from training.export import (
        RECOMMENDED_THRESHOLD,
        ROCKET_ENSEMBLE_THRESHOLD,
        ROCKET_THRESHOLD,
        recommended_threshold,
    )

    x, y = _shapes(np.random.default_rng(7), 90)
    sure = {}
    for smoothing in (0.0, 0.1):
        net, _ = _fit(rocket_label_smoothing=smoothing)
        with torch.no_grad():
            p = torch.softmax(net(torch.from_numpy(x)), 1).numpy()
        assert (p.argmax(1) == y).mean() >= 0.95
        sure[smoothing] = float(np.median(p.max(1)))
    assert sure[0.0] > 0.95 > sure[0.1]  # smoothed, its new examples would seldom pass 0.95
    assert recommended_threshold({"members": [{"kind": "rocket"}]}) == ROCKET_THRESHOLD > RECOMMENDED_THRESHOLD
    pair = recommended_threshold({"members": [{"kind": "rocket"}, {"kind": "rocket"}]})
    assert pair == ROCKET_ENSEMBLE_THRESHOLD and RECOMMENDED_THRESHOLD < pair < ROCKET_THRESHOLD  # averaged: less sure
    assert recommended_threshold({"members": []}) == RECOMMENDED_THRESHOLD
    for members in ([{"kind": "cnn"}], [{"kind": "cnn"}, {"kind": "rocket"}], [{"member": 0}]):
        assert recommended_threshold({"members": members}) == RECOMMENDED_THRESHOLD  # CNNs keep 0.7


def test_an_ensemble_with_a_member_exports_with_parity(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    net, _ = _fit()
    model = Ensemble([net]).eval()
    x, _ = _shapes(np.random.default_rng(9), 30)
    path = str(tmp_path / "m.onnx")
    torch.onnx.export(model, torch.from_numpy(x[:1]), path, input_names=["features"],
                      output_names=["probabilities"], dynamic_axes={"features": {0: "n"}},
                      opset_version=17, dynamo=False)
    got = ort.InferenceSession(path, providers=["CPUExecutionProvider"]).run(None, {"features": x})[0]
    with torch.no_grad():
        want = model(torch.from_numpy(x)).numpy()
    assert np.abs(got - want).max() < 1e-4
    assert np.allclose(got.sum(1), 1.0, atol=1e-5)


def test_members_merged_for_export_give_the_ensembles_probabilities(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    nets = [_fit(seed_offset=k)[0] for k in range(3)]  # each its own channels, biases and head
    x, _ = _shapes(np.random.default_rng(9), 30)
    for members in (nets[:2], nets):
        model = Ensemble(members).eval()
        graph = MergedMembers.of(model)
        with torch.no_grad():
            want, got = model(torch.from_numpy(x)).numpy(), graph(torch.from_numpy(x)).numpy()
        assert np.abs(got - want).max() < 1e-5
        assert np.abs(want - Ensemble(members[:1])(torch.from_numpy(x)).detach().numpy()).max() > 1e-3  # all count
        path = str(tmp_path / f"m{len(members)}.onnx")
        torch.onnx.export(graph, torch.from_numpy(x[:1]), path, input_names=["features"],
                          output_names=["probabilities"], dynamic_axes={"features": {0: "n"}}, opset_version=17,
                          dynamo=False, do_constant_folding=False)  # as training.export writes it
        onnx_got = ort.InferenceSession(path, providers=["CPUExecutionProvider"]).run(None, {"features": x})[0]
        assert np.abs(onnx_got - want).max() < 1e-4
    from training.model import GestureCNN

    cnn = GestureCNN(2, 3, np.zeros(2), np.ones(2)).eval()
    assert MergedMembers.of(Ensemble([nets[0], cnn])) is None  # a CNN among them: the ensemble itself
    assert MergedMembers.of(cnn) is None and MergedMembers.of(Ensemble([])) is None


def test_the_plan_gives_continuous_raw_data_without_repeats_the_member_and_keeps_cnns_elsewhere():
    from hmi.recognition.dataset import GestureDataset, Recording, Stream, Take
    from hmi.recognition.features import FeatureSpec
    from training.train import TrainSettings, plan_members

    rec = Recording("r", np.arange(10) / 50.0, np.zeros((10, 1)), ("gyro_x_dps",))
    takes = [Take(g, rec) for g in ("nod", "nod", "shake", "shake")]
    fixed, trimmed = FeatureSpec(("gyro_x_dps",), fixed_s=3.0), FeatureSpec(("gyro_x_dps",))
    plan = lambda data, spec, **kw: (lambda s: (s.members, s.rocket_members))(  # noqa: E731
        plan_members(data, spec, TrainSettings(**kw)))
    with_rest = GestureDataset("d", takes=takes + [Take("rest", rec)])
    assert plan(with_rest, fixed) == (0, 2)  # two random-convolution members (training.members.ROCKET_MEMBERS)
    rates = FeatureSpec(("gyro_x_dps",), fixed_s=3.0, integrate=("gyro_x_dps",))
    assert plan(with_rest, rates) == (2, 0)  # rate channels keep the CNNs
    assert plan(with_rest, FeatureSpec(("gyro_x_dps",), fixed_s=8.5)) == (2, 0)  # so do long windows
    assert plan(GestureDataset("d", takes=takes), trimmed) == (2, 0)  # takes alone
    again = Stream("s", rec, [(0.0, 1.0, "nod"), (1.5, 2.5, "nod")])  # a nod again within a window
    assert plan(GestureDataset("d", takes=takes, streams=[again]), fixed) == (2, 0)
    assert plan(with_rest, fixed, repeats=True) == (2, 0)  # hmi train --repeats
    assert plan(with_rest, fixed, members=3) == (3, 0)  # hmi train --members 3
    assert plan(with_rest, fixed, rocket_members=2) == (0, 2)
    assert plan(with_rest, fixed, members=1, rocket_members=1) == (1, 1)


def test_progress_and_the_card_name_the_members(capsys):
    from training.export import _members
    from training.outcome import ProgressLines

    report = ProgressLines(SimpleNamespace(members=1, rocket_members=1, max_epochs=10))
    for done in range(1, 12):
        report(done, 11, 0.25)
    out = capsys.readouterr().out
    assert "(member 1 of 1, epoch 1)" in out and "(random-convolution member 1 of 1), loss 0.250" in out
    assert _members([{"kind": "cnn"}, {"kind": "cnn"}, {"kind": "rocket"}]) == (
        "2 CNNs, 1 random-convolution member (MiniRocket's kernels, a trained head)")
    assert _members([{"member": 0}]) == "1 CNN"  # models trained before the member had kinds


def test_the_benchmarks_set_reads_each_setting_as_its_declared_type():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from protocol_settings import settings_from

    s = settings_from(["members=0", "rocket_members=1", "repeats=true", "rocket_decay=0.1", "window_s=4"])
    assert (s.members, s.rocket_members, s.repeats, s.rocket_decay, s.window_s) == (0, 1, True, 0.1, 4.0)
    assert type(s.rocket_members) is int and type(s.window_s) is float  # range(rocket_members) works
    assert settings_from(["rocket_members=None"]).rocket_members is None
    with pytest.raises(SystemExit, match="takes a whole number"):
        settings_from(["rocket_members=one"])


def test_the_benchmarks_time_a_window_one_at_a_time_after_a_warm_up():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from protocol_settings import window_times

    seen = []
    times = window_times(lambda w: seen.append(w.shape), np.zeros((1, 3, 8)), rounds=4, runs=7)
    assert len(seen) == 20 + 4 * 7 and set(seen) == {(1, 3, 8)}  # every call one window, as live
    assert times.shape == (7,) and (times >= 0).all()


def test_the_peers_read_takes_of_unequal_length_zero_padded_as_the_archive_gives_them():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from takes_protocol import fixed_length, unequal, zero_padded

    from hmi.recognition.dataset import Recording

    short = Recording("a", np.arange(3) / 10.0, np.array([[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]]), ("x", "y"))
    long = Recording("b", np.arange(5) / 10.0, np.ones((5, 2)), ("x", "y"))
    assert np.array_equal(zero_padded(short, 5), [[1, 2, 3, 0, 0], [4, 5, 6, 0, 0]])  # as recorded, zeros after
    assert np.array_equal(zero_padded(long, 4), np.ones((2, 4)))  # a longer one cut at the end
    assert fixed_length(short).shape == fixed_length(long).shape == (2, 128)  # resampled, both fill it
    assert unequal([("g", short)], [("g", long)]) and not unequal([("g", long)], [("h", long)])


def test_the_peers_run_on_each_seed_as_ours_and_give_the_mean_and_spread(monkeypatch):
    """aeon's classifiers faked at the import (a peer right on every take but, for an odd seed, the
    first): ``takes_protocol.peers`` fits one per seed, gives the mean and the sd over them, and
    times the first seed's only."""
    import importlib.machinery
    import sys
    import types
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from takes_protocol import peers, spread_of

    from hmi.recognition.dataset import Recording

    fitted, predicted = [], []

    class Peer:
        def __init__(self, random_state, n_jobs):
            self.seed = random_state
            fitted.append(random_state)

        def fit(self, x, y):
            return self

        def predict(self, x):
            predicted.append(self.seed)
            out = np.where(x.mean(axis=(1, 2)) < 0.5, "a", "b")
            if self.seed % 2 and len(out) > 1:
                out[0] = "b" if out[0] == "a" else "a"
            return out

    aeon = types.ModuleType("aeon")
    aeon.__spec__ = importlib.machinery.ModuleSpec("aeon", None)
    convolution = types.ModuleType("aeon.classification.convolution_based")
    convolution.MiniRocketClassifier = convolution.MultiRocketHydraClassifier = Peer
    distances = types.ModuleType("aeon.distances")
    distances.dtw_distance = lambda q, r: float(np.abs(q - r).sum())
    for name, module in (("aeon", aeon), ("aeon.classification", types.ModuleType("aeon.classification")),
                         ("aeon.classification.convolution_based", convolution), ("aeon.distances", distances)):
        monkeypatch.setitem(sys.modules, name, module)

    def take(label, i):  # a rises below 0.5, b falls above it
        x = np.linspace(0.0, 0.4, 8) if label == "a" else np.linspace(1.4, 1.0, 8)
        return label, Recording(f"{label}{i}", np.arange(8) / 10.0, (x + 0.01 * i)[:, None], ("x",))

    train = [take("a", 0), take("b", 0)]
    test = [take("a", 1), take("a", 2), take("b", 1), take("b", 2)]
    accuracy, timing, spread = peers(train, test, seeds=(0, 1))
    assert fitted == [0, 1, 0, 1]  # each random-convolution peer once a seed
    assert accuracy["MiniRocket"] == accuracy["MultiRocket-Hydra"] == 0.875  # 1.0 and 0.75
    assert spread["MiniRocket"] == 0.125 and spread_of(accuracy, spread, "MiniRocket") == "0.875 ± 0.125"
    assert accuracy["1-NN DTW"] == 1.0 and spread["1-NN DTW"] == 0.0  # no randomness: once
    assert set(timing) == {"MiniRocket", "MultiRocket-Hydra"}
    assert predicted.count(1) == 2 and predicted.count(0) > 2 * 20  # timed one window at a time on seed 0 only
    assert peers(train, test)[0]["MiniRocket"] == 1.0  # seed 0 alone, as before


def test_few_performances_give_the_heads_more_draws():
    from hmi.recognition.dataset import GestureDataset, Recording, Stream, Take
    from hmi.recognition.features import FeatureSpec
    from training.members import head_draws
    from training.train import TrainSettings, plan_members

    rec = Recording("r", np.arange(10) / 50.0, np.zeros((10, 1)), ("adc0",))

    def data(nods, shakes):
        takes = [Take("nod", rec)] * nods + [Take("shake", rec)] * shakes + [Take("rest", rec)] * 9
        return GestureDataset("d", takes=takes)

    draws = {(n, s): head_draws(data(n, s), TrainSettings()) for n, s in ((1, 5), (2, 2), (3, 5), (5, 5), (9, 9))}
    assert draws == {(1, 5): 10, (2, 2): 5, (3, 5): 4, (5, 5): 3, (9, 9): 3}  # the fewest: at least 3
    streamed = GestureDataset("d", takes=data(1, 5).takes, streams=[Stream("s", rec, [(0.0, 0.1, "nod")])])
    assert head_draws(streamed, TrainSettings()) == 5  # a stream's labelled nod counts
    assert head_draws(data(1, 5), TrainSettings(rocket_draws=12)) == 12  # as given, when more
    assert head_draws(data(1, 5), TrainSettings(rocket_draw_performances=0)) == 3  # off
    planned = plan_members(data(1, 5), FeatureSpec(("adc0",), fixed_s=3.0), TrainSettings())
    assert (planned.rocket_members, planned.rocket_draws) == (2, 10)
    assert plan_members(data(1, 5), FeatureSpec(("adc0",), fixed_s=3.0), planned).rocket_draws == 10  # once
    cnns = plan_members(data(1, 5), FeatureSpec(("adc0",)), TrainSettings())  # takes alone: CNNs
    assert (cnns.members, cnns.rocket_members, cnns.rocket_draws) == (4, 0, 3)  # no head, nothing drawn for it


def test_ridge_head_is_the_ridge_solution_at_the_penalty_with_least_leave_one_out_error():
    """... and the scores it gives as each example's left out are the ridge's refitted without it."""
    from training.rocket import RIDGE_PENALTIES, fit_ridge_head

    rng = np.random.default_rng(5)
    y = np.repeat([0, 1, 2], 4)
    feats = rng.normal(0, 1, (12, 40)) + 2.0 * np.eye(3)[y] @ rng.normal(0, 1, (3, 40))
    head = torch.nn.Linear(40, 4)  # a 4th label (rest) without examples
    penalty, left_out = fit_ridge_head(head, torch.tensor(feats, dtype=torch.float32), torch.tensor(y), scale=5.0)
    targets = -np.ones((12, 4))
    targets[np.arange(12), y] = 1.0

    def ridge(x, t, a):  # the primal solution with an unpenalised intercept
        xm, tm = x.mean(0), t.mean(0)
        w = np.linalg.solve((x - xm).T @ (x - xm) + a * np.eye(x.shape[1]), (x - xm).T @ (t - tm))
        return w, tm - xm @ w

    def scores_left_out(a):  # each example's scores from the ridge fitted on the others
        out = []
        for i in range(12):
            keep = np.arange(12) != i
            w, b = ridge(feats[keep], targets[keep], a)
            out.append(feats[i] @ w + b)
        return np.array(out)

    def loo(a):
        return ((scores_left_out(a) - targets) ** 2).mean()

    assert penalty == pytest.approx(min(RIDGE_PENALTIES, key=loo))
    np.testing.assert_allclose(left_out.numpy(), scores_left_out(penalty), atol=1e-6)
    w, b = ridge(feats, targets, penalty)
    np.testing.assert_allclose(head.weight.detach().numpy(), 5.0 * w.T, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(head.bias.detach().numpy(), 5.0 * b, rtol=1e-4, atol=1e-5)
    rest = head.weight.detach().numpy()[3]
    assert np.allclose(head.bias.detach().numpy()[3], -5.0) and np.allclose(rest, 0, atol=1e-5)  # no examples


def test_alternating_members_pool_every_other_kernel_over_its_valid_part_only():
    from training.rocket import alternate_split

    split = alternate_split([1, 3])
    assert split[0][0][:3] == [0, 2, 4] and split[0][1][:3] == [1, 3, 5] and split[1][0][:2] == [1, 3]
    assert all(sorted(pad + valid) == list(range(84)) for pad, valid in split)
    rng = np.random.default_rng(2)
    net = RocketMember(1, 2, np.zeros(1), np.ones(1), 40, rng, biases_per_kernel=1, alternate=True)
    x = torch.zeros(1, 1, 40)
    x[0, 0, :] = 100.0  # a level step at the window's ends, nothing inside: zero padding makes edges
    with torch.no_grad():
        net.level.fill_(10.0)  # over 10 (in units of the step's width)
        feats = net.ppv(x).numpy().reshape(len(net.dilations), 84)
    padded, valid = feats[:, :42], feats[:, 42:]
    assert (valid < 1e-3).all()  # inside the window a zero-sum kernel on a constant gives 0
    assert (padded.max(1) > 0.02).all()  # a padded kernel sees the ends


def test_ridge_head_from_many_examples_is_the_same_solution_as_from_few():
    """More takes than features (a large dataset): the scatter matrix's form gives the Gram matrix's answer."""
    from training.rocket import fit_ridge_head

    rng = np.random.default_rng(6)
    y = np.repeat([0, 1], 15)
    feats = rng.normal(0, 1, (30, 20)) + np.eye(2)[y] @ rng.normal(0, 1, (2, 20))
    wide = np.hstack([feats, np.zeros((30, 20))])  # 40 features: the Gram matrix's form
    narrow, dual = torch.nn.Linear(20, 3), torch.nn.Linear(40, 3)
    a = fit_ridge_head(narrow, torch.tensor(feats, dtype=torch.float32), torch.tensor(y), 1.0)
    b = fit_ridge_head(dual, torch.tensor(wide, dtype=torch.float32), torch.tensor(y), 1.0)
    assert a[0] == b[0]
    np.testing.assert_allclose(a[1].numpy(), b[1].numpy(), atol=1e-6)
    np.testing.assert_allclose(narrow.weight.detach().numpy(), dual.weight.detach().numpy()[:, :20], atol=1e-5)
    np.testing.assert_allclose(narrow.bias.detach().numpy(), dual.bias.detach().numpy(), atol=1e-5)


def test_a_heads_probabilities_for_each_take_left_out_are_a_head_fitted_without_its_examples():
    """The warm-started, shortened refit (training.rocket.left_out_probabilities) against heads fitted
    from scratch on the other takes' examples; a take unlike the rest of its label is named as the
    others say, where the head of all the takes fits it."""
    from training.rocket import _fit_head, left_out_probabilities
    from training.train import TrainSettings

    rng = np.random.default_rng(2)
    y_takes = np.repeat([0, 1, 2], 3)
    centres = rng.normal(0, 1, (3, 12)) * 2.0
    takes = centres[y_takes] + rng.normal(0, 0.5, (9, 12))
    takes[8] = centres[0] + rng.normal(0, 0.5, 12)  # a take of label 2 that looks like label 0
    copies = takes[np.repeat(np.arange(9), 4)] + rng.normal(0, 0.3, (36, 12))  # each take's own copies
    feats = torch.tensor(np.concatenate([takes, copies]), dtype=torch.float32)
    groups = np.concatenate([np.arange(9), np.repeat(np.arange(9), 4)])
    y = torch.from_numpy(np.concatenate([y_takes, y_takes[np.repeat(np.arange(9), 4)]]))
    settings = TrainSettings()
    head = torch.nn.Linear(12, 4)
    _fit_head(head, feats, y, settings)
    with torch.no_grad():
        assert head(feats[8:9]).argmax().item() == 2  # fitted on it: its own label
    p = left_out_probabilities(head, feats, y, groups, settings)
    assert p.shape == (9, 4) and np.allclose(p.sum(1), 1.0, atol=1e-5)
    for take in (0, 4, 8):
        fresh = torch.nn.Linear(12, 4)
        keep = torch.from_numpy(groups != take)
        _fit_head(fresh, feats[keep], y[keep], settings)
        with torch.no_grad():
            expected = torch.softmax(fresh(feats[take:take + 1]), -1)[0].numpy()
        np.testing.assert_allclose(p[take], expected, atol=0.03)
    assert p[8].argmax() == 0 and list(p[3:8].argmax(1)) == list(y_takes[3:8])  # label 1's, label 2's others
