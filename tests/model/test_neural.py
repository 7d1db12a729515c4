import math
import os
import pickle
import signal
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import gaussian_filter1d
from scipy.stats import spearmanr
from sklearn.exceptions import NotFittedError
from skorch.callbacks import Callback

from skvprseq import LeakyReLUMSELoss, SeqLengthMLP, SeqLengthRegressor

SMALL = {"hidden_layer_sizes": (16,), "max_epochs": 5}


def _plain_loss(pred, target, beta, gamma):
    total = 0.0
    for p, t in zip(pred, target):
        e = t - p
        total += (beta * e if e >= 0 else gamma * e) ** 2
    return total / len(pred)


@given(
    values=st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=1, max_size=40),
    beta=st.floats(0, 5),
    gamma=st.floats(0, 5),
)
def test_loss_is_the_papers_formula(values, beta, gamma):
    pred = torch.tensor([p for p, _ in values], dtype=torch.float64)
    target = torch.tensor([t for _, t in values], dtype=torch.float64)
    want = _plain_loss(pred.tolist(), target.tolist(), beta, gamma)
    loss = LeakyReLUMSELoss(beta=beta, gamma=gamma)
    assert float(loss(pred, target)) == pytest.approx(want, rel=1e-9, abs=1e-12)
    # A column against a vector, either way round, is the same row-by-row comparison.
    assert float(loss(pred[:, None], target)) == pytest.approx(want, rel=1e-9, abs=1e-12)
    assert float(loss(pred, target[:, None])) == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_loss_numbers_and_gradients():
    loss = LeakyReLUMSELoss()  # beta=1, gamma=0.01
    pred = torch.tensor([1.0, 5.0, 3.0, 9.0], requires_grad=True)
    target = torch.tensor([3.0, 5.0, 1.0, 13.0])
    value = loss(pred, target)
    # Errors 2, 0, -2, 4: (4 + 0 + 0.0004 + 16) / 4.
    assert float(value.detach()) == pytest.approx(20.0004 / 4)
    value.backward()
    # d/dp of (beta e)^2 / n is -2 beta^2 e / n, of (gamma e)^2 / n is -2 gamma^2 e / n.
    np.testing.assert_allclose(pred.grad.numpy(), [-1.0, -0.0, 0.0001, -2.0], atol=1e-7)
    assert "beta=1.0, gamma=0.01" in repr(loss)


@pytest.mark.parametrize(
    ("pred", "target"),
    [((4, 1), (3,)), ((4, 2), (4,)), ((4,), (4, 2)), ((2, 2), (4,)), ((4, 1, 1), (4,))],
)
def test_loss_refuses_to_broadcast(pred, target):
    with pytest.raises(ValueError, match="must have the same shape"):
        LeakyReLUMSELoss()(torch.zeros(pred), torch.zeros(target))


@pytest.mark.parametrize("name", ["beta", "gamma"])
def test_loss_rejects_negative_slopes(name):
    rule = (
        rf"The '{name}' parameter of LeakyReLUMSELoss.__init__ must be a finite float in the range"
    )
    with pytest.raises(ValueError, match=rf"{rule} \[0\.0, inf\)\. Got -0\.1 instead\."):
        LeakyReLUMSELoss(**{name: -0.1})
    with pytest.raises(ValueError, match=rf"{rule} \[0\.0, inf\)\. Got inf instead\."):
        LeakyReLUMSELoss(**{name: float("inf")})


def test_mlp_architecture_and_private_seed():
    state = torch.random.get_rng_state()
    mlp = SeqLengthMLP(7, (5, 3), seed=4)
    # Building the network draws nothing from torch's global generator.
    assert torch.equal(torch.random.get_rng_state(), state)
    layers = list(mlp.layers)
    kinds = [type(layer).__name__ for layer in layers]
    assert kinds == ["Linear", "ReLU", "Linear", "ReLU", "Linear"]
    assert [(lin.in_features, lin.out_features) for lin in layers[::2]] == [(7, 5), (5, 3), (3, 1)]
    for linear in layers[::2]:
        bound = 1 / math.sqrt(linear.in_features)  # torch's default nn.Linear init bounds
        assert linear.weight.abs().max() <= bound and linear.bias.abs().max() <= bound
    same = SeqLengthMLP(7, (5, 3), seed=4)
    other = SeqLengthMLP(7, (5, 3), seed=5)
    for a, b, c in zip(mlp.parameters(), same.parameters(), other.parameters()):
        assert torch.equal(a, b) and not torch.equal(a, c)
    x = torch.ones(2, 7)
    h = torch.relu(layers[2](torch.relu(layers[0](x))))
    assert torch.equal(mlp(x), layers[4](h))
    assert SeqLengthMLP(3, (), seed=0)(torch.zeros(4, 3)).shape == (4, 1)
    with pytest.raises(
        ValueError,
        match=r"each of hidden_layer_sizes must be an int in the range \[1, inf\), got 0",
    ):
        SeqLengthMLP(3, (4, 0))


def _data(n=120, d=6, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, d))
    y = np.clip(np.round(9 + 4 * X[:, 0] + 2 * X[:, 1]), 1, 21)
    return X, y


def test_same_random_state_gives_identical_predictions_whatever_the_global_state():
    X, y = _data()
    predictions = []
    for global_seed in (1, 2):
        torch.manual_seed(global_seed)
        predictions.append(SeqLengthRegressor(**SMALL, random_state=3).fit(X, y).predict(X))
    np.testing.assert_array_equal(predictions[0], predictions[1])
    other = SeqLengthRegressor(**SMALL, random_state=4).fit(X, y).predict(X)
    assert not np.array_equal(predictions[0], other)


def test_concurrent_fits_in_threads_are_reproducible():
    X, y = _data()
    alone = SeqLengthRegressor(**SMALL, random_state=0).fit(X, y).predict(X)

    def fit(_):
        return SeqLengthRegressor(**SMALL, random_state=0).fit(X, y).predict(X)

    with ThreadPoolExecutor(4) as pool:
        for predicted in pool.map(fit, range(4)):
            np.testing.assert_array_equal(predicted, alone)


def test_torch_threads_are_set_for_the_fit_and_restored():
    X, y = _data()
    before = torch.get_num_threads()
    seen = []

    class Probe(SeqLengthMLP):
        def forward(self, X):
            seen.append(torch.get_num_threads())
            return super().forward(X)

    reg = SeqLengthRegressor(**SMALL, n_threads=1, random_state=0)
    net = reg._make_net(X.shape[1], None, 0, 0).set_params(module=Probe)
    reg._make_net = lambda *args: net
    reg.fit(X, y).predict(X)
    assert set(seen) == {1}
    assert torch.get_num_threads() == before


def test_validation_is_the_contiguous_tail():
    X, y = _data(n=50)
    reg = SeqLengthRegressor(
        **{**SMALL, "max_epochs": 2}, patience=None, validation_fraction=0.3, random_state=0
    ).fit(X, y)
    n_valid = math.ceil(0.3 * 50)
    epoch = reg.net_.history[-1]
    assert sum(batch.get("train_batch_size", 0) for batch in epoch["batches"]) == 50 - n_valid
    # The recorded validation loss is the loss on the last n_valid rows, in order.
    z = (y - y[: 50 - n_valid].mean()) / y[: 50 - n_valid].std()
    with torch.no_grad():
        out = reg.net_.module_(torch.as_tensor(X[-n_valid:], dtype=torch.float32))[:, 0]
    want = _plain_loss(out.tolist(), z[-n_valid:].tolist(), 1.0, 0.01)
    assert epoch["valid_loss"] == pytest.approx(want, rel=1e-5)
    assert reg.target_mean_ == pytest.approx(y[:35].mean())
    assert reg.target_scale_ == pytest.approx(y[:35].std())


def test_validation_gap_and_no_validation():
    X, y = _data(n=40)
    reg = SeqLengthRegressor(**SMALL, patience=None, validation_gap=5, random_state=0).fit(X, y)
    batches = reg.net_.history[-1]["batches"]
    assert sum(b.get("train_batch_size", 0) for b in batches) == 40 - 16 - 5
    assert sum(b.get("valid_batch_size", 0) for b in batches) == 16
    reg = SeqLengthRegressor(**SMALL, validation_fraction=0.0, random_state=0).fit(X, y)
    batches = reg.net_.history[-1]["batches"]
    assert sum(b.get("train_batch_size", 0) for b in batches) == 40
    assert "valid_loss" not in reg.net_.history[-1]


def test_paper_validation_fraction_on_paper_split():
    # 765 chunks: train + valid = the first 382; 0.4 of them is the paper's 153.
    assert len(SeqLengthRegressor()._split_rows(382)[1]) == 153
    assert len(SeqLengthRegressor(validation_fraction=0.4)._split_rows(385)[1]) == 154


def test_float32_inside_float64_out_and_raw_lengths():
    X, y = _data()
    reg = SeqLengthRegressor(**SMALL, standardize_target=False, random_state=0).fit(
        X.astype(np.float32), y.astype(np.int64)
    )
    assert all(p.dtype == torch.float32 for p in reg.net_.module_.parameters())
    predicted = reg.predict(X)
    assert predicted.dtype == np.float64 and predicted.shape == (len(X),)
    assert not np.array_equal(predicted, np.round(predicted))
    assert (reg.target_mean_, reg.target_scale_) == (0.0, 1.0)
    assert reg.n_iter_ == len(reg.net_.history) <= 5


def test_early_stopping_stops_and_restores_the_best_epoch():
    X, y = _data()
    reg = SeqLengthRegressor(
        (16,), max_epochs=300, patience=2, lr=0.05, random_state=0, gamma=1.0
    ).fit(X, y)
    losses = [epoch["valid_loss"] for epoch in reg.net_.history]
    assert reg.n_iter_ < 300
    best = int(np.argmin(losses))
    assert reg.n_iter_ >= best + 1 + 2 - 1
    # The restored weights are those of the best epoch: their validation loss is the best.
    n_train = 120 - 48
    z = (y - y[:n_train].mean()) / y[:n_train].std()
    with torch.no_grad():
        out = reg.net_.module_(torch.as_tensor(X[n_train:], dtype=torch.float32))[:, 0]
    assert _plain_loss(out.tolist(), z[n_train:].tolist(), 1.0, 1.0) == pytest.approx(
        losses[best], rel=1e-5
    )


def test_defaults_learn_where_the_papers_training_values_do_not():
    # About the defaults (see the docstring): 600 rows of 40 features, 10 of them driven by a
    # latent that varies smoothly along the route, like appearance variation of chunks.
    rng = np.random.default_rng(0)
    latent = gaussian_filter1d(rng.standard_normal(900), 15)
    latent = (latent - latent.mean()) / latent.std()
    loadings = rng.uniform(0.5, 1.5, 40) * (np.arange(40) < 10)
    X = latent[:, None] * loadings + 0.5 * rng.standard_normal((900, 40))
    y = np.clip(2 * np.round((11 - 4 * latent + rng.normal(0, 1.0, 900)) / 2) - 1, 1, 21)
    predicted = SeqLengthRegressor(random_state=0).fit(X[:600], y[:600]).predict(X[600:])
    assert spearmanr(predicted, y[600:])[0] > 0.85
    # gamma = beta / 100: under-predictions are rare.
    assert np.mean(predicted < y[600:]) < 0.05
    paper = SeqLengthRegressor(
        lr=1e-4, max_epochs=10, patience=3, standardize_target=False, random_state=0
    )
    # After 10 short epochs the output is still near its initialization: far too short.
    assert np.mean(paper.fit(X[:600], y[:600]).predict(X[600:]) < y[600:]) > 0.8


def test_progress_is_an_epoch_bar_that_keeps_the_net_picklable(capsys):
    X, y = _data()
    regressor = SeqLengthRegressor(**SMALL, progress=True, random_state=0).fit(X, y)
    assert "progress" in dict(regressor.net_.callbacks_)
    # Off a terminal the bar stays hidden, and nothing is printed.
    assert capsys.readouterr() == ("", "")
    restored = pickle.loads(pickle.dumps(regressor))
    np.testing.assert_array_equal(restored.predict(X), regressor.predict(X))
    quiet = SeqLengthRegressor(**SMALL, random_state=0).fit(X, y)
    assert "progress" not in dict(quiet.net_.callbacks_)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"beta": -1.0}, "'beta' parameter of SeqLengthRegressor must be a finite float"),
        ({"gamma": -0.5}, "'gamma' parameter of SeqLengthRegressor must be a finite float"),
        ({"lr": 0.0}, "'lr' parameter"),
        ({"validation_fraction": 1.0}, "'validation_fraction' parameter"),
        ({"patience": 0}, "'patience' parameter"),
        (
            {"hidden_layer_sizes": (8, 0)},
            r"each of hidden_layer_sizes must be an int in the range \[1, inf\), got 0",
        ),
        (
            {"hidden_layer_sizes": (8, 2.5)},
            r"each of hidden_layer_sizes must be an int .*, got 2\.5",
        ),
    ],
)
def test_bad_parameters(params, match):
    X, y = _data()
    with pytest.raises((ValueError, TypeError), match=match):
        SeqLengthRegressor(**params).fit(X, y)


def test_bad_data():
    X, y = _data()
    reg = SeqLengthRegressor(**SMALL)
    with pytest.raises(ValueError, match="Found array with dim 3"):
        reg.fit(X.reshape(-1, 2, 3), y)
    X_nan = X.copy()
    X_nan[3, 2] = np.nan
    with pytest.raises(ValueError, match="Input X contains NaN"):
        reg.fit(X_nan, y)
    with pytest.raises(ValueError, match="Input y contains infinity"):
        reg.fit(X, np.where(np.arange(len(y)) == 5, np.inf, y))
    with pytest.raises(ValueError, match="n_samples=1"):
        reg.fit(X[:1], y[:1])
    with pytest.raises(ValueError, match="leave no training rows"):
        SeqLengthRegressor(validation_gap=200).fit(X, y)
    with pytest.raises(NotFittedError):
        reg.predict(X)
    reg.fit(X, y)
    with pytest.raises(ValueError, match="X has 5 features, but SeqLengthRegressor is expecting 6"):
        reg.predict(X[:, :5])


@settings(max_examples=10, deadline=None)
@given(n=st.integers(2, 60), fraction=st.sampled_from([0.0, 0.1, 0.25, 0.4, 0.5, 0.9]))
def test_split_rows_cover_head_and_tail(n, fraction):
    reg = SeqLengthRegressor(validation_fraction=fraction)
    n_valid = math.ceil(round(fraction * n, 9))
    if n - n_valid < 1:
        with pytest.raises(ValueError, match=f"n_samples={n}"):
            reg._split_rows(n)
        return
    train, valid = reg._split_rows(n)
    assert train.tolist() == list(range(n - n_valid))
    assert valid.tolist() == list(range(n - n_valid, n))


def _member_seeds(random_state, n_networks):
    # The documented draw: one (init, shuffle) pair per network, in order.
    rng = np.random.RandomState(random_state)
    return [tuple(int(s) for s in pair) for pair in rng.randint(2**31 - 1, size=(n_networks, 2))]


def _fit_one_network(X, y, init_seed, shuffle_seed, **params):
    """One network fitted as the single-network regressor always fitted it, by hand."""
    reg = SeqLengthRegressor(**params)
    train, valid = reg._split_rows(len(X))
    mean, scale = y[train].mean(), y[train].std()
    target = ((y - mean) / scale).astype(np.float32)[:, None]
    net = reg._make_net(X.shape[1], (train, valid), init_seed, shuffle_seed)
    net.fit(X.astype(np.float32), target)
    return net, mean, scale


def _raw_outputs(net, X):
    with torch.no_grad():
        return net.module_(torch.as_tensor(X, dtype=torch.float32))[:, 0].double().numpy()


def test_one_network_is_the_single_network_regressor():
    X, y = _data()
    reg = SeqLengthRegressor(**SMALL, n_networks=1, random_state=3).fit(X, y)
    assert reg.get_params()["n_networks"] == 1 == SeqLengthRegressor().n_networks
    ((init_seed, shuffle_seed),) = _member_seeds(3, 1)
    # The seeds a single network always drew: randint(int32 max, size=2).
    assert [init_seed, shuffle_seed] == np.random.RandomState(3).randint(2**31 - 1, size=2).tolist()
    net, mean, scale = _fit_one_network(X, y, init_seed, shuffle_seed, **SMALL)
    want = mean + scale * net.predict(X.astype(np.float32)).reshape(-1).astype(np.float64)
    np.testing.assert_array_equal(reg.predict(X), want)
    assert reg.nets_ == [reg.net_]
    assert reg.n_iter_ == len(net.history) == len(reg.net_.history)


def test_ensemble_predicts_the_mean_of_its_networks():
    X, y = _data()
    reg = SeqLengthRegressor(**SMALL, n_networks=3, random_state=0).fit(X, y)
    assert len(reg.nets_) == 3 and reg.net_ is reg.nets_[0]
    outputs = []
    for member, (init_seed, shuffle_seed) in zip(reg.nets_, _member_seeds(0, 3)):
        net, mean, scale = _fit_one_network(X, y, init_seed, shuffle_seed, **SMALL)
        # Each member is the network fitted alone with its seeds.
        np.testing.assert_array_equal(_raw_outputs(member, X), _raw_outputs(net, X))
        outputs.append(_raw_outputs(net, X))
    assert not np.array_equal(outputs[0], outputs[1])
    total = np.zeros(len(X))
    for output in outputs:
        total += output
    want = mean + scale * total / 3
    np.testing.assert_allclose(reg.predict(X), want, rtol=1e-12, atol=1e-9)
    assert reg.n_iter_ == max(len(net.history) for net in reg.nets_)
    # Its first network is the single network of the same random_state.
    single = SeqLengthRegressor(**SMALL, random_state=0).fit(X, y)
    np.testing.assert_array_equal(_raw_outputs(reg.nets_[0], X), _raw_outputs(single.net_, X))


def test_ensemble_is_reproducible():
    X, y = _data()
    params = {**SMALL, "n_networks": 3}
    torch.manual_seed(1)
    first = SeqLengthRegressor(**params, random_state=5).fit(X, y).predict(X)
    torch.manual_seed(2)
    again = SeqLengthRegressor(**params, random_state=5).fit(X, y).predict(X)
    np.testing.assert_array_equal(first, again)
    other = SeqLengthRegressor(**params, random_state=6).fit(X, y).predict(X)
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("n_networks", [0, -2, 2.5, "3", None])
def test_bad_n_networks(n_networks):
    X, y = _data()
    match = r"'n_networks' parameter of SeqLengthRegressor must be an int in the range \[1, inf\)"
    with pytest.raises(ValueError, match=match):
        SeqLengthRegressor(**SMALL, n_networks=n_networks).fit(X, y)


def test_ensemble_save_and_load(tmp_path):
    pytest.importorskip("safetensors")
    from skvprseq import SeqLengthModulator, load_length_rule, paper_pipeline, save_length_rule

    rng = np.random.default_rng(0)
    windows = rng.standard_normal((90, 12, 16)).astype(np.float32)
    windows[:, :, :4] *= np.linspace(0.2, 3, 90)[:, None, None]
    Y = np.sort(rng.random((90, 11)), axis=1)
    model = paper_pipeline(
        select__alpha=0.0,
        regress__hidden_layer_sizes=(16, 8),
        regress__max_epochs=10,
        regress__n_networks=3,
        regress__random_state=0,
    )
    modulator = SeqLengthModulator(model, target_recall=0.6).fit(windows, Y)
    directory = save_length_rule(modulator, tmp_path / "model")
    weights = sorted(path.name for path in directory.glob("*.safetensors"))
    assert weights == [f"modulator.estimator_.regress.nets_.{i}.safetensors" for i in range(3)]
    loaded = load_length_rule(directory)
    regress = loaded.estimator_["regress"]
    assert len(regress.nets_) == 3 and regress.net_ is regress.nets_[0]
    assert regress.n_networks == 3
    np.testing.assert_array_equal(
        loaded.estimator_.predict(windows), modulator.estimator_.predict(windows)
    )
    np.testing.assert_array_equal(loaded.predict(windows), modulator.predict(windows))
    for saved, restored in zip(modulator.estimator_["regress"].nets_, regress.nets_):
        assert len(saved.history) == len(restored.history)


# Ctrl-C and devices.


class _InterruptAfter(Callback):
    """Sends this process a SIGINT (Ctrl-C) at the end of an epoch."""

    def __init__(self, epochs):
        self.epochs = epochs

    def on_epoch_end(self, net, **kwargs):
        if len(net.history) == self.epochs:
            os.kill(os.getpid(), signal.SIGINT)


def test_ctrl_c_during_training_propagates(monkeypatch):
    X, y = _data()
    regressor = SeqLengthRegressor((8,), max_epochs=50, patience=None, random_state=0)
    make_net = regressor._make_net

    def with_interrupt(*args, **kwargs):
        net = make_net(*args, **kwargs)
        net.callbacks = [*net.callbacks, ("interrupt", _InterruptAfter(2))]
        return net

    monkeypatch.setattr(regressor, "_make_net", with_interrupt)
    # Python's own handler, as in a script (a test runner or an earlier test may have left
    # SIGINT ignored, and an ignored Ctrl-C is left ignored).
    outside = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            regressor.fit(X, y)  # skorch alone returns after 2 epochs, as if trained
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, outside)
    assert not hasattr(regressor, "net_")


@pytest.mark.parametrize(
    ("device", "match"), [("cuda", "needs CUDA"), ("gpu0", "is not a torch device")]
)
def test_an_unusable_device_is_named_before_training(device, match):
    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("CUDA is available here")
    with pytest.raises(ValueError, match=f"device='{device}' {match}"):
        SeqLengthRegressor(device=device).fit(*_data())
