"""The sequence-length regressor: an MLP trained by skorch with the paper's Leaky-ReLU MSE loss."""

import itertools
import math
import signal
import threading
from contextlib import contextmanager
from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data
from skorch import NeuralNetRegressor
from skorch.callbacks import Callback, EarlyStopping
from skorch.dataset import ValidSplit
from skorch.utils import noop
from tqdm.auto import tqdm

from .._compat import _fit_context, validate_params
from .._constraints import (
    HOLDOUT_FRACTION,
    NON_NEGATIVE_INT,
    NON_NEGATIVE_REAL,
    POSITIVE_INT,
    POSITIVE_REAL,
    StrictInterval,
)
from .._validation import check_value

# The saved mean of the targets: any finite number.
_FINITE = StrictInterval(Real, None, None, closed="neither")
# The largest training history a load reads (JSON; a few kilobytes per hundred epochs).
_MAX_HISTORY_BYTES = 64 * 2**20


def _loading_device(device):
    """``device`` if saved networks can be loaded onto it here, else a ValueError naming it."""
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError) as error:
        raise ValueError(f"device={device!r} is not a torch device: {error}") from None
    if parsed.type == "meta":
        raise ValueError(
            f"device={device!r} holds no data, only shapes: load onto a device with memory, "
            "such as 'cpu'"
        )
    try:
        torch.empty(0, device=parsed)
    except (RuntimeError, AssertionError) as error:  # torch asserts where CUDA is missing
        raise ValueError(
            f"device={device!r} cannot be used here ({error}): load with device='cpu'"
        ) from None
    return device


def _as_pair(pred, target):
    """``(pred, target)`` of one shape: equal shapes pass, ``(n, 1)`` with ``(n,)`` is flattened."""
    if pred.shape == target.shape:
        return pred, target
    shapes = {tuple(pred.shape), tuple(target.shape)}
    n = pred.shape[0] if pred.ndim else None
    if shapes == {(n,), (n, 1)}:
        return pred.reshape(-1), target.reshape(-1)
    raise ValueError(
        f"pred and target must have the same shape (or be (n, 1) and (n,)), got "
        f"{tuple(pred.shape)} and {tuple(target.shape)}"
    )


@contextmanager
def _interrupts_propagate():
    """Let Ctrl-C stop the program, not only the training.

    skorch's ``partial_fit`` catches ``KeyboardInterrupt`` to end training early and returns
    as if it had finished, which inside a script, a search or the command line would carry
    on with a half-trained network. While this is active (in the main thread, where signal
    handlers live), a SIGINT is noted before it reaches skorch, and ``KeyboardInterrupt``
    raised again once skorch has returned.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):  # SIG_IGN, or a handler set outside Python: leave it alone
        yield
        return
    interrupted = []

    def note_and_pass_on(signum, frame):
        interrupted.append(signum)
        previous(signum, frame)

    signal.signal(signal.SIGINT, note_and_pass_on)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        raise KeyboardInterrupt


@contextmanager
def _torch_threads(n_threads):
    """Run torch with ``n_threads`` intra-op threads (None: as it is), then restore."""
    if n_threads is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n_threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


class LeakyReLUMSELoss(torch.nn.Module):
    """The paper's Leaky-ReLU MSE loss (eq. 4-5): under-prediction costs more than over-prediction.

    ``mean(LeakyReLU(target - pred) ** 2)`` with ``LeakyReLU(e) = beta * e`` for ``e >= 0``
    (the prediction is too short) and ``gamma * e`` for ``e < 0`` (too long). The paper uses
    ``beta=1, gamma=0.01``: a length predicted 10 frames too short costs 10 000 times more
    than one 10 frames too long.

    Shapes: ``pred`` and ``target`` must have the same shape, with one exception: a column
    ``(n, 1)`` against a vector ``(n,)`` (either way round) is compared row by row after
    flattening both. Anything else raises, so ``(n, 1) - (n,)`` can never broadcast silently
    to ``(n, n)``.

    Parameters
    ----------
    beta : float, default=1.0
        Slope for under-prediction (``target - pred >= 0``), non-negative.
    gamma : float, default=0.01
        Slope for over-prediction (``target - pred < 0``), non-negative.

    Examples
    --------
    >>> import torch
    >>> from skvprseq import LeakyReLUMSELoss
    >>> loss = LeakyReLUMSELoss(beta=1.0, gamma=0.5)
    >>> float(loss(torch.tensor([1.0, 5.0]), torch.tensor([3.0, 1.0])))  # (2**2 + 2**2) / 2
    4.0
    """

    @validate_params(
        {"beta": [NON_NEGATIVE_REAL], "gamma": [NON_NEGATIVE_REAL]},
        prefer_skip_nested_validation=True,
    )
    def __init__(self, beta=1.0, gamma=0.01):
        super().__init__()
        self.beta = float(beta)
        self.gamma = float(gamma)

    def forward(self, pred, target):
        """Mean squared leaky error over all elements.

        Parameters
        ----------
        pred, target : torch.Tensor
            Predicted and true lengths, of one shape (or ``(n, 1)`` and ``(n,)``).

        Returns
        -------
        loss : torch.Tensor
            The scalar loss.
        """
        pred, target = _as_pair(pred, target)
        error = target - pred
        return torch.where(error >= 0, self.beta * error, self.gamma * error).square().mean()

    def extra_repr(self):
        """The parameters torch shows in the module's repr.

        Returns
        -------
        str
            ``beta`` and ``gamma``.
        """
        return f"beta={self.beta}, gamma={self.gamma}"


def _layer_sizes(hidden_layer_sizes):
    """The widths of the hidden layers as a tuple of positive ints: a check of each value of a
    sequence, which a parameter constraint cannot make."""
    return tuple(
        check_value(h, POSITIVE_INT, "each of hidden_layer_sizes") for h in hidden_layer_sizes
    )


class SeqLengthMLP(torch.nn.Module):
    """A multilayer perceptron with ReLU hidden layers and one output, seeded privately.

    The weights are drawn with PyTorch's default scheme for :class:`torch.nn.Linear`
    (Kaiming-uniform weights, uniform biases) from a :class:`torch.Generator` seeded with
    ``seed``, never from torch's global generator: the same seed gives the same network in
    any process and thread, whatever else draws random numbers at the same time.

    Parameters
    ----------
    n_features : int
        Input size.
    hidden_layer_sizes : tuple of int, default=(128, 128, 128)
        Width of each hidden layer; ``()`` gives a linear model.
    seed : int, default=0
        Seed of the weight initialization.

    Examples
    --------
    >>> import torch
    >>> from skvprseq import SeqLengthMLP
    >>> SeqLengthMLP(4, (8,), seed=0)(torch.zeros(2, 4)).shape
    torch.Size([2, 1])
    """

    @validate_params(
        {
            "n_features": [POSITIVE_INT],
            "hidden_layer_sizes": ["array-like"],
            "seed": [NON_NEGATIVE_INT],
        },
        prefer_skip_nested_validation=True,
    )
    def __init__(self, n_features, hidden_layer_sizes=(128, 128, 128), seed=0):
        super().__init__()
        sizes = [int(n_features), *_layer_sizes(hidden_layer_sizes)]
        generator = torch.Generator().manual_seed(int(seed))
        layers = []
        for fan_in, fan_out in zip(sizes, [*sizes[1:], 1]):
            # skip_init: no draw from the global generator, the private one fills the layer.
            linear = torch.nn.utils.skip_init(torch.nn.Linear, fan_in, fan_out)
            torch.nn.init.kaiming_uniform_(linear.weight, a=math.sqrt(5), generator=generator)
            bound = 1.0 / math.sqrt(fan_in)
            torch.nn.init.uniform_(linear.bias, -bound, bound, generator=generator)
            layers += [linear, torch.nn.ReLU()]
        self.layers = torch.nn.Sequential(*layers[:-1])

    def forward(self, X):
        """The raw predicted lengths of a batch (call the module instead, as torch does).

        Parameters
        ----------
        X : torch.Tensor of shape (n_samples, n_features)
            Features of the chunks.

        Returns
        -------
        lengths : torch.Tensor of shape (n_samples, 1)
            Unrounded lengths.
        """
        return self.layers(X)


class _EpochProgress(Callback):
    """A progress bar over the training epochs, with the latest losses (on a terminal only)."""

    def on_train_begin(self, net, **kwargs):
        self.bar_ = tqdm(total=net.max_epochs, desc="training", unit="epoch", disable=None)

    def on_epoch_end(self, net, **kwargs):
        losses = {k: f"{v:.3g}" for k, v in net.history[-1].items() if k.endswith("_loss")}
        self.bar_.set_postfix(losses, refresh=False)
        self.bar_.update()

    def on_train_end(self, net, **kwargs):
        self.bar_.close()
        del self.bar_  # a fitted net must stay picklable


class SeqLengthRegressor(RegressorMixin, BaseEstimator):
    """Regress the required sequence length with an MLP and the Leaky-ReLU MSE loss (skorch).

    ``fit`` builds a :class:`skorch.NeuralNetRegressor` around :class:`SeqLengthMLP` and
    :class:`LeakyReLUMSELoss`, trains it with Adam and stops early on the loss of a
    validation tail, and keeps the fitted net in ``net_`` (``n_networks`` of them in
    ``nets_``, see below). The validation rows are the
    *last* ``validation_fraction`` of the rows, not a shuffled sample: consecutive chunks
    overlap, so a shuffled validation set would hold near-copies of training chunks and
    stop too late. ``validation_gap`` rows between the two parts can be dropped as well
    (:func:`chunk_gap` gives the value that makes them disjoint in frames).

    The network runs in float32. Targets are standardized (on the training rows) before
    training and predictions mapped back, which changes only the scale of the loss: for
    ``s = mu + sigma * z``, ``LeakyReLU(s - s_hat) = sigma * LeakyReLU(z - z_hat)`` because
    the Leaky ReLU is positively homogeneous, so the minimizer is the same and ``beta`` and
    ``gamma`` keep their meaning; only the effective step size changes. Without it, an MLP
    whose output starts near 0 must first learn an offset of about 10 frames.

    The paper trained with Adam, learning rate 1e-4, batch size 32 and early stopping with
    patience 3, for about 10 epochs. The defaults keep Adam and the batch size, standardize
    the targets and differ in ``lr`` (1e-3), ``max_epochs`` (300, a bound) and ``patience``
    (20): with the paper's values the network barely leaves its initialization, and with
    ``gamma = beta / 100`` the validation loss is dominated by the few under-predicted rows
    and fluctuates, so a short patience stops while the network is still learning. The
    measurements behind these choices are in the user guide (:ref:`model`). Pass
    ``lr=1e-4, max_epochs=10, patience=3, standardize_target=False`` to train as the paper
    did.

    Ensembles: with ``n_networks > 1``, ``fit`` trains that many networks on the same rows,
    one after the other, each with its own weight initialization and mini-batch order
    (each with its own early stopping), and ``predict`` returns the mean of their
    predictions. A single early-stopped network depends on its seeds: another
    ``random_state`` moves its predictions, and the grid lengths and Sects % they snap to.
    The mean of ``n`` networks moves about ``sqrt(n)`` times less, for ``n`` times the fit
    and prediction time (the user guide measures what that does to Sects %,
    :ref:`seed-dependence`). :func:`paper_protocol` averages 3; the default, 1, is the
    paper's single network.

    Reproducibility: the weights come from a private :class:`torch.Generator` and the
    mini-batch order from another, both seeded from ``random_state``; nothing touches
    torch's global generator, so the same ``random_state`` and data give identical
    predictions whatever runs concurrently, in threads, processes or Dask workers (on the
    CPU). ``random_state`` draws an (initialization, shuffling) pair of seeds per network,
    in order, so the first network of an ensemble is the network that ``n_networks=1``
    fits with the same ``random_state``.

    Parameters
    ----------
    hidden_layer_sizes : tuple of int, default=(128, 128, 128)
        Width of each hidden layer (the paper: 3 layers of 128).
    beta : float, default=1.0
        Loss slope for under-prediction (see :class:`LeakyReLUMSELoss`).
    gamma : float, default=0.01
        Loss slope for over-prediction.
    lr : float, default=1e-3
        Adam learning rate (the paper: 1e-4).
    batch_size : int, default=32
        Mini-batch size, for training and prediction.
    max_epochs : int, default=300
        Upper bound on the number of passes over the training rows.
    n_networks : int, default=1
        Number of networks to train and average (see Ensembles above); 1 is the paper's
        single network.
    patience : int or None, default=20
        Stop after this many epochs without a relative improvement of 1e-4 of the validation
        loss, and restore the weights of the best epoch. ``None`` trains ``max_epochs``.
    validation_fraction : float, default=0.4
        The last ``ceil(validation_fraction * n_samples)`` rows are held out for early
        stopping. 0.4 reproduces the paper's 30 % train / 20 % validation when the
        regressor is fitted on the first half of a :func:`paper_split`. With 0, all rows
        train and early stopping watches the training loss.
    validation_gap : int, default=0
        Rows dropped between the training rows and the validation tail.
    standardize_target : bool, default=True
        Train on standardized targets (see above).
    device : str, default="cpu"
        Torch device. The determinism above is for the CPU.
    n_threads : int or None, default=1
        Torch intra-op threads while fitting and predicting (torch's setting is restored
        afterwards); ``None`` leaves it alone. Networks this small gain nothing from more
        threads and lose badly when the cores are busy: parallelize a search across fits
        (``n_jobs``) instead. One thread everywhere also keeps the arithmetic the same in the
        main process and in Dask workers.
    random_state : int, RandomState instance or None, default=None
        Seeds weight initialization and mini-batch shuffling of every network. Pass an int
        for reproducible fits.
    progress : bool, default=False
        Show a progress bar over the epochs, with the latest losses, when the output is a
        terminal (one bar per network). ``net_.history`` holds the losses either way.

    Attributes
    ----------
    nets_ : list of skorch.NeuralNetRegressor
        The ``n_networks`` fitted nets, in the order of their seeds; ``nets_[i].history``
        holds the per-epoch losses of each.
    net_ : skorch.NeuralNetRegressor
        The first fitted net, ``nets_[0]``: the only one when ``n_networks=1``.
    n_iter_ : int
        Number of epochs trained: the largest over the networks.
    target_mean_, target_scale_ : float
        The standardization of the targets (0 and 1 when ``standardize_target=False``).
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of str
        Names of the features seen during fit, when ``X`` has string column names.

    See Also
    --------
    SeqLengthModulator : Snaps these raw predictions to the grid of sequence lengths.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import SeqLengthRegressor
    >>> rng = np.random.default_rng(0)
    >>> X = rng.standard_normal((200, 5))
    >>> y = np.round(9 + 4 * X[:, 0])
    >>> reg = SeqLengthRegressor((16,), max_epochs=30, random_state=0).fit(X, y)
    >>> predicted = reg.predict(X)
    >>> predicted.shape, predicted.dtype
    ((200,), dtype('float64'))
    >>> bool(np.mean(predicted >= y - 1) > 0.9)  # gamma < beta: it errs on the long side
    True

    Three networks, averaged:

    >>> ensemble = SeqLengthRegressor((16,), max_epochs=30, n_networks=3, random_state=0)
    >>> ensemble = ensemble.fit(X, y)
    >>> len(ensemble.nets_), ensemble.net_ is ensemble.nets_[0]
    (3, True)
    >>> members = [ensemble.target_mean_ + ensemble.target_scale_ * net.predict(
    ...     X.astype(np.float32)).ravel() for net in ensemble.nets_]
    >>> bool(np.allclose(ensemble.predict(X), np.mean(members, axis=0)))
    True
    """

    # The layers of hidden_layer_sizes are checked one by one in _layer_sizes, and whether
    # torch can use the device in fit.
    _parameter_constraints = {
        "hidden_layer_sizes": ["array-like", POSITIVE_INT],
        "beta": [NON_NEGATIVE_REAL],
        "gamma": [NON_NEGATIVE_REAL],
        "lr": [POSITIVE_REAL],
        "batch_size": [POSITIVE_INT],
        "max_epochs": [POSITIVE_INT],
        "n_networks": [POSITIVE_INT],
        "patience": [POSITIVE_INT, None],
        "validation_fraction": [HOLDOUT_FRACTION],
        "validation_gap": [NON_NEGATIVE_INT],
        "standardize_target": ["boolean"],
        "device": [str],
        "n_threads": [POSITIVE_INT, None],
        "random_state": ["random_state"],
        "progress": ["boolean"],
    }

    def __init__(
        self,
        hidden_layer_sizes=(128, 128, 128),
        *,
        beta=1.0,
        gamma=0.01,
        lr=1e-3,
        batch_size=32,
        max_epochs=300,
        n_networks=1,
        patience=20,
        validation_fraction=0.4,
        validation_gap=0,
        standardize_target=True,
        device="cpu",
        n_threads=1,
        random_state=None,
        progress=False,
    ):
        self.hidden_layer_sizes = hidden_layer_sizes
        self.beta = beta
        self.gamma = gamma
        self.lr = lr
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.n_networks = n_networks
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.validation_gap = validation_gap
        self.standardize_target = standardize_target
        self.device = device
        self.n_threads = n_threads
        self.random_state = random_state
        self.progress = progress

    def _hidden_sizes(self):
        hidden = self.hidden_layer_sizes
        return _layer_sizes([hidden] if isinstance(hidden, Integral) else hidden)

    def _split_rows(self, n_samples):
        """``(train, valid)`` row indices: the head, and the tail after the gap."""
        # round() first: 0.4 * 385 is 154.00000000000003 in floating point.
        n_valid = math.ceil(round(self.validation_fraction * n_samples, 9))
        gap = self.validation_gap if n_valid else 0
        n_train = n_samples - n_valid - gap
        if n_train < 1:
            raise ValueError(
                f"validation_fraction={self.validation_fraction} and validation_gap="
                f"{self.validation_gap} leave no training rows with n_samples={n_samples}"
            )
        rows = np.arange(n_samples)
        return rows[:n_train], rows[n_train + gap :]

    def _make_net(self, n_features, split, init_seed, shuffle_seed):
        """The skorch net, configured but not trained (``split=None``: no validation)."""
        if split is None:
            train_split, monitor = None, "train_loss"
        else:
            train_split, monitor = ValidSplit([split]), "valid_loss"
        callbacks = [("progress", _EpochProgress())] if self.progress else []
        if self.patience is not None:
            stopper = EarlyStopping(
                monitor=monitor, patience=self.patience, load_best=True, sink=noop
            )
            callbacks.append(("early_stopping", stopper))
        return NeuralNetRegressor(
            SeqLengthMLP,
            module__n_features=n_features,
            module__hidden_layer_sizes=self._hidden_sizes(),
            module__seed=init_seed,
            criterion=LeakyReLUMSELoss,
            criterion__beta=self.beta,
            criterion__gamma=self.gamma,
            optimizer=torch.optim.Adam,
            lr=self.lr,
            batch_size=self.batch_size,
            max_epochs=self.max_epochs,
            train_split=train_split,
            callbacks=callbacks,
            iterator_train__shuffle=True,
            iterator_train__generator=torch.Generator().manual_seed(shuffle_seed),
            device=self.device,
            verbose=0,
        )

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Train the network on features ``X`` and required lengths ``y``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Features, e.g. the selected, standardized appearance variation of each chunk,
            rows in route order.
        y : array-like of shape (n_samples,)
            Required sequence length of each row.

        Returns
        -------
        self : SeqLengthRegressor
        """
        X, y = validate_data(self, X, y, dtype=np.float32, y_numeric=True)
        self._hidden_sizes()  # fail on bad layer sizes before any work
        self._check_device()
        train, valid = self._split_rows(X.shape[0])
        y = y.astype(np.float64)
        if self.standardize_target:
            mean, scale = float(y[train].mean()), float(y[train].std())
            scale = scale if scale > 0 else 1.0
        else:
            mean, scale = 0.0, 1.0
        rng = check_random_state(self.random_state)
        # One (init, shuffle) pair per network, drawn in this order: the first network gets
        # the seeds a single network always got.
        seeds = rng.randint(np.iinfo(np.int32).max, size=(self.n_networks, 2))
        # Writable arrays (copied only if needed): torch warns on read-only ones.
        X = np.require(X, requirements=["C", "W"])
        target = np.require(((y - mean) / scale)[:, None], np.float32, ["C", "W"])
        split = (train, valid) if valid.size else None
        with _torch_threads(self.n_threads), _interrupts_propagate():
            self.nets_ = [
                self._make_net(X.shape[1], split, int(init_seed), int(shuffle_seed)).fit(X, target)
                for init_seed, shuffle_seed in seeds
            ]
        self.net_ = self.nets_[0]
        self.n_iter_ = max(len(net.history) for net in self.nets_)
        self.target_mean_ = mean
        self.target_scale_ = scale
        return self

    def _check_device(self):
        try:
            device = torch.device(self.device)
        except RuntimeError as error:
            raise ValueError(f"device={self.device!r} is not a torch device: {error}") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(
                f"device={self.device!r} needs CUDA, which this torch cannot use "
                "(torch.cuda.is_available() is False); use device='cpu'"
            )

    def _save_state(self, storage):
        """The fitted state, for :func:`save_length_rule`: the weights (safetensors) and
        training history (JSON) of each network go to files of the save, named in ``nets_``."""
        files = []
        for index, net in enumerate(self.nets_):
            weights = storage.new_file(f"nets_.{index}.safetensors")
            history = storage.new_file(f"nets_.{index}.history.json")
            net.save_params(f_params=weights, f_history=history, use_safetensors=True)
            files.append([weights.name, history.name])
        state = {
            "nets_": files,
            "n_iter_": self.n_iter_,
            "target_mean_": self.target_mean_,
            "target_scale_": self.target_scale_,
            "n_features_in_": self.n_features_in_,
        }
        if hasattr(self, "feature_names_in_"):
            state["feature_names_in_"] = self.feature_names_in_
        return state

    def _load_state(self, state, storage):
        """Restore what :meth:`_save_state` exported onto ``storage.device`` (which becomes
        the ``device`` parameter), checking every field, and each network's tensors against
        the layer sizes before the network is built."""
        self.set_params(device=_loading_device(storage.device))
        n_features = check_value(state["n_features_in_"], POSITIVE_INT, "n_features_in_")
        n_iter = check_value(state["n_iter_"], NON_NEGATIVE_INT, "n_iter_")
        mean = check_value(state["target_mean_"], _FINITE, "target_mean_")
        scale = check_value(state["target_scale_"], POSITIVE_REAL, "target_scale_")
        files = state["nets_"]
        if not isinstance(files, list) or len(files) != self.n_networks:
            raise ValueError(
                f"nets_ must name the files of n_networks={self.n_networks} networks, got "
                f"{str(files)[:80]}"
            )
        if "feature_names_in_" in state:
            names = state["feature_names_in_"]
            if not isinstance(names, np.ndarray) or names.shape != (n_features,):
                raise ValueError(f"feature_names_in_ must hold {n_features} names")
            self.feature_names_in_ = names
        nets = []
        for entry in files:
            if not isinstance(entry, list) or len(entry) != 2:
                raise ValueError(f"a network's files must be [weights, history], got {entry!r}")
            weights = storage.file(entry[0], "network weights")
            history = storage.file(entry[1], "a training history", max_bytes=_MAX_HISTORY_BYTES)
            self._check_saved_weights(weights, n_features)
            net = self._make_net(n_features, split=None, init_seed=0, shuffle_seed=0)
            net.initialize().load_params(f_params=weights, f_history=history, use_safetensors=True)
            nets.append(net)
        self.nets_, self.net_ = nets, nets[0]
        self.n_iter_, self.n_features_in_ = n_iter, n_features
        self.target_mean_, self.target_scale_ = mean, scale

    def _check_saved_weights(self, path, n_features):
        """The tensors of a saved network must be those the layer sizes imply (read from the
        safetensors header only, before the network is built)."""
        from safetensors import safe_open

        sizes = [n_features, *self._hidden_sizes(), 1]
        expected = {}
        for index, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
            expected[f"layers.{2 * index}.weight"] = [fan_out, fan_in]
            expected[f"layers.{2 * index}.bias"] = [fan_out]
        try:
            with safe_open(str(path), framework="numpy") as tensors:
                found = {key: list(tensors.get_slice(key).get_shape()) for key in tensors.keys()}
        except Exception as error:  # safetensors raises its own error types for corrupt files
            raise ValueError(f"{path} is not a safetensors file: {error}") from error
        if found != expected:
            raise ValueError(
                f"{path} holds tensors {found} but the saved layer sizes {sizes} need {expected}"
            )

    def __sklearn_is_fitted__(self):
        # n_features_in_ is set before fit can still fail on too few rows.
        return hasattr(self, "net_")

    def predict(self, X):
        """Predict raw (unrounded) sequence lengths.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Features of the chunks.

        Returns
        -------
        lengths : ndarray of float64, shape (n_samples,)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float32, reset=False)
        X = np.require(X, requirements=["C", "W"])
        with _torch_threads(self.n_threads):
            outputs = [net.predict(X).reshape(-1) for net in self.nets_]
        return self._destandardized(outputs)

    def _destandardized(self, outputs):
        """The networks' outputs averaged (in float64) and brought back to lengths."""
        z = np.mean(outputs, axis=0, dtype=np.float64)
        return self.target_mean_ + self.target_scale_ * z

    def _forward(self, X):
        """:meth:`predict` of features already checked (float32, ``(n_samples, n_features)``),
        for a robot's one window at a time: each network's layers applied in numpy, without
        skorch's data loader and torch's per-operation dispatch (about 4 times faster for one
        row). The layers are :class:`SeqLengthMLP`'s (affine maps, ReLU between); numpy's
        products may round the last bit differently from torch's."""
        outputs = []
        for layers in self._numpy_layers():
            values = np.asarray(X, dtype=np.float32)
            for weight, bias in layers[:-1]:
                values = values @ weight + bias
                np.maximum(values, 0, out=values)
            weight, bias = layers[-1]
            outputs.append((values @ weight + bias).reshape(-1))
        return self._destandardized(outputs)

    def _numpy_layers(self):
        """Each network's affine layers as float32 ``(weight.T, bias)`` pairs, read once per
        fit."""
        cached = getattr(self, "_layers_cache", None)
        if cached is None or cached[0] is not self.nets_:
            layers = [
                [
                    (
                        layer.weight.detach().cpu().numpy().T.copy(),
                        layer.bias.detach().cpu().numpy().copy(),
                    )
                    for layer in net.module_.layers
                    if isinstance(layer, torch.nn.Linear)
                ]
                for net in self.nets_
            ]
            cached = self._layers_cache = (self.nets_, layers)
        return cached[1]
