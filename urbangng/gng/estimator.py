"""The GNG2D estimator: the training phase of Martínez, Oliver, Tortosa and Vicent.

The reconstruction phase lives in :mod:`urbangng.reconstruction`; this module only
learns node positions from points.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import math
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from urbangng._errors import NotFittedError, ParameterError
from urbangng._support.points import as_points, as_weights, count_distinct, has_more_distinct
from urbangng._support.progress import stage
from urbangng._support.signals import query_on_every_core
from urbangng.gng import _kernels, _sampling, training
from urbangng.gng._budget import CEILING_PER_NODE, ConvergenceWatch, floor_signals
from urbangng.gng._grid import SearchGrid
from urbangng.gng._start import spread_start
from urbangng.gng.lloyd import lloyd_polish
from urbangng.gng.parameters import GNG_CONSTRAINTS, MAX_LLOYD_ITER, check_gng_values

__all__ = [
    "GNG2D",
    "MAX_LLOYD_ITER",
]

log = logging.getLogger(__name__)

#: What fit learns: reading one of these before fit raises NotFittedError.
_FITTED_ATTRIBUTES = frozenset({
    "nodes_", "local_counter_", "n_relocated_", "n_dead_", "history_",
    "n_iter_", "epoch_length_", "n_epochs_", "n_grid_refills_", "n_lloyd_iter_", "sample_error_", "converged_",
})


class GNG2D:
    """Growing-neural-gas simplifier of 2D point sets (training phase of GNG2D).

    ``M = n_nodes`` nodes learn the distribution of the input points by
    competitive learning. Each *signal* is one original point drawn at random
    (uniformly, or with probability proportional to its weight); its nearest node
    (the winner, ``s1``) moves a fraction ``eps_winner`` of the way towards it and
    the second and third nearest nodes (``s2``, ``s3``) a fraction
    ``eps_neighbor``; the winner's local counter is incremented. After every
    epoch of ``epoch_length`` signals, every node that won no signal in that epoch
    is *dead* and is moved to the position of a random original point (drawn like
    a signal), and all counters are reset to zero for the next epoch. Training
    stops after ``n_iter`` signals.

    Units, exactly:

    * one **iteration** is one signal;
    * ``n_iter`` (the paper's *It*) is the total number of signals;
    * ``epoch_length`` (the paper's *λ*) is the number of signals between two
      dead-node checks. The paper writes λ "of order O(10²·N)"; urbangng reads N
      there as the number of nodes, so the default is ``100 * n_nodes`` signals:
      on average a hundred wins per node per epoch, which makes a live node in
      the sparsest part of a city very unlikely to be taken for a dead one. The
      literal reading (100 passes over all points per epoch) is
      ``epoch_length=100 * len(points)``.

    Parameters
    ----------
    n_nodes : int
        Number of nodes ``M`` to learn, an integer from 3 to 2**25 and fewer
        than the distinct input points (required, no default).
    eps_winner : float, default 0.1
        Step of the winner, in (0, 1], default 0.1.
    eps_neighbor : float, default 0.001
        Step of the second and third nearest nodes, in (0, eps_winner], default 0.001. The paper
        asks for ``eps_winner`` much larger than ``eps_neighbor``; a large
        neighbour step pulls nodes together and blurs the shape. The default
        pair gave the lowest quantization error and the highest area IoU of
        the pairs measured, on every input of the parameter study
        (docs/parameters.md).
    epoch_length : int or None, default None
        Signals per epoch λ, an integer from 1 to 2**62 (at most 1,000,000
        epochs), default None for ``100 * n_nodes``.
    n_iter : int, "auto" or None, default None
        Total signals It, an integer from 1 to 2**62, ``"auto"``, or None for
        ``3000 * n_nodes`` (the default). That is thirty epochs of the default
        length and about three thousand wins per node. Measured:
        within 1% of the converged error on the bundled samples and 1.3-1.4%
        on synthetic cities; ``1000 * n_nodes`` is within 1-3.5% in a third of
        the time, ``10_000 * n_nodes`` within 0.2% (docs/parameters.md).
        ``"auto"`` (the default of :func:`urbangng.simplify` and of every
        face) is a budget by convergence before a polish (``lloyd_iter > 0``,
        the constant schedule): training stops at the first epoch end past
        ``2500 * n_nodes`` signals where the error on a fixed sample of the
        points improved by less than 0.2% over four epochs, and at
        ``3000 * n_nodes`` at the latest (:mod:`urbangng.gng._budget`). Without
        a polish, or under the exponential schedule, it is ``3000 * n_nodes``:
        no earlier stop measured kept the error. An auto run that stopped after
        ``K`` signals gives the same nodes, bit for bit, as ``n_iter=K``.
    init : {"spread", "sample", "uniform"}, default "spread"
        Initial node positions, ``"spread"``, ``"sample"`` or ``"uniform"``,
        default ``"spread"``. ``"spread"`` draws ``n_nodes`` distinct input
        points with probability proportional to the distance to their 8th
        nearest neighbour (times the square root of their weight), so that the
        start nodes' density is the square root of the signal density, as for a
        quantizer of least mean squared error. ``"sample"`` draws them in
        proportion to the signal density (by weight when weights are given):
        online training moves nodes only locally, and from there it settles
        with too many nodes in dense districts (measured: 4% to 79% more
        quantization error at 1000 signals per node, the more the larger the
        city; docs/parameters.md). ``"uniform"`` draws them
        uniformly in the bounding box of the points (the paper's literal "random
        positions in R²"; nodes that start in empty space die and are relocated
        at the end of the first epoch).
    schedule : {"constant", "exponential"}, default "constant"
        Step-size schedule, ``"constant"`` or ``"exponential"``, default ``"constant"``.
        ``"constant"`` keeps both steps fixed (the paper). ``"exponential"``
        multiplies both by ``final_step_ratio ** (t / n_iter)`` at signal ``t``
        (updated every 1024 signals), so nodes stop jittering at the end.
    final_step_ratio : float, default 0.01
        Ratio of the last to the first step size under the exponential
        schedule, in (0, 1], default 0.01. Ignored by the constant schedule.
    random_state : int, numpy.random.Generator or None, default None
        Seed of every random step (initial positions, signals, relocations), an
        integer >= 0, a Generator or None, default None (a fresh seed). The
        same seed and data give bit-identical nodes.
    progress : bool, default False
        Whether to show a progress bar (tqdm) over the signals, True or False,
        default False.
    n_jobs : int or None, default 1
        Threads of the training, a positive integer, -1 for every core, or
        None for 1, default 1. With 1, training is the paper's loop, one
        signal after another, exactly (bit for bit the plain reference). With
        more, it runs in the *batch-synchronous* mode: the signals (the same,
        in the same order) are taken in batches of ``min(n_nodes, 1024)``;
        the three nearest nodes of every signal of a batch are searched in
        parallel against the nodes as they were at the batch's start, then the
        moves are applied in order. The result is the same for every
        ``n_jobs`` > 1, whatever the number of threads or cores, but it is not
        the serial result: within a batch a signal does not see the moves of
        the ones before it. Measured: the quantization error stays within
        0.5% of serial training, but on the two-core virtual machine of the
        benchmarks the mode ran slower than serial, idle or not (a batch is
        searched, then moved: a second pass per signal that a second thread
        does not win back; benchmarks/README.md). Keep 1 unless a benchmark
        on your machine shows a gain.
    lloyd_iter : int, default 0
        Exact Lloyd (k-means) iterations after training, an integer from 0
        to 10,000, default 0 (none: the paper's nodes). Each iteration moves
        every node to the weighted centroid of the points nearest to it
        (:func:`urbangng.gng.lloyd.lloyd_polish`); they stop early once no
        point changes node. The polish can only lower the quantization
        error. Measured from the default training: 5 iterations bring it from
        0.93-1.09x to 0.87-1.04x full k-means' on the bundled samples and
        synthetic cities (benchmarks/README.md). ``local_counter_``, ``history_``
        and the other training statistics describe the training before it.

    Attributes
    ----------
    nodes_ : ndarray of shape (n_nodes, 2)
        Learned node positions, in the units of the input.
    local_counter_ : ndarray of shape (n_nodes,)
        Wins of each node during the last epoch (which is shorter than
        ``epoch_length`` when ``n_iter`` is not a multiple of it).
    n_relocated_ : ndarray of shape ``(n_epochs_ - 1,)``
        Number of dead nodes relocated at the end of each epoch. The last epoch
        has no relocation step (training ends), so it has no entry.
    n_dead_ : int
        Nodes that won nothing in the last epoch (``local_counter_ == 0``).
    history_ : ndarray of shape ``(n_epochs_,)``
        Quantization error per epoch: the mean squared distance (units²) from each
        signal of the epoch to its winner, measured before the winner moves. It is
        the online estimate of the quantization error under the signal
        distribution and costs nothing extra to compute.
    n_iter_, epoch_length_, n_epochs_ : int
        The budget actually used (defaults resolved; for ``n_iter="auto"``,
        the signals trained before the stop).
    sample_error_ : ndarray
        With a budget by convergence: the mean squared distance from the
        fixed sample's points to their nearest node after each epoch the
        stop read (from four epochs before its floor on; empty otherwise).
    converged_ : bool
        Whether a budget by convergence stopped before its ceiling.
    n_grid_refills_ : int
        Times the search grid refiled nodes: one node carried to another
        cell's slots, or the whole grid sorted after many relocations (a
        speed diagnostic only).
    n_lloyd_iter_ : int
        Lloyd iterations the polish ran (at most ``lloyd_iter``; fewer once
        converged).

    Reading any of these before :meth:`fit` raises
    :class:`urbangng.NotFittedError` (an ``AttributeError``, so
    ``hasattr(gng, "nodes_")`` is False until then).

    Notes
    -----
    GNG2D follows the scikit-learn estimator conventions without depending on
    it: :meth:`get_params` and :meth:`set_params` read the parameters from
    ``__init__``, so ``sklearn.base.clone`` and parameter searches work, and
    ``fit(X, y=None, *, sample_weight=None)`` has scikit-learn's signature.

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng import GNG2D
    >>> rng = np.random.default_rng(0)
    >>> points = rng.normal(size=(5000, 2))
    >>> gng = GNG2D(50, random_state=0).fit(points)
    >>> gng.nodes_.shape
    (50, 2)
    """

    #: What each parameter may be (:data:`urbangng.gng.parameters.GNG_CONSTRAINTS`), checked by :meth:`fit`.
    _parameter_constraints = GNG_CONSTRAINTS

    def __init__(
        self,
        n_nodes: int,
        *,
        eps_winner: float = 0.1,
        eps_neighbor: float = 0.001,
        epoch_length: int | None = None,
        n_iter: int | None = None,
        init: Literal["spread", "sample", "uniform"] = "spread",
        schedule: Literal["constant", "exponential"] = "constant",
        final_step_ratio: float = 0.01,
        random_state: int | np.random.Generator | None = None,
        progress: bool = False,
        n_jobs: int | None = 1,
        lloyd_iter: int = 0,
    ) -> None:
        self.n_nodes = n_nodes
        self.eps_winner = eps_winner
        self.eps_neighbor = eps_neighbor
        self.epoch_length = epoch_length
        self.n_iter = n_iter
        self.init = init
        self.schedule = schedule
        self.final_step_ratio = final_step_ratio
        self.random_state = random_state
        self.progress = progress
        self.n_jobs = n_jobs
        self.lloyd_iter = lloyd_iter

    def __repr__(self) -> str:
        # Every parameter, in the order of __init__: with plain values the repr
        # evaluates back to an equal estimator.
        params = ", ".join(f"{name}={value!r}" for name, value in self.get_params(deep=False).items())
        return f"{type(self).__name__}({params})"

    # --------------------------------------------------- scikit-learn contract
    @classmethod
    def _get_param_names(cls) -> list[str]:
        """The parameter names of ``__init__``, in its order (as scikit-learn reads them)."""
        signature = inspect.signature(cls.__init__)
        return [p.name for p in signature.parameters.values()
                if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The parameters of this estimator, as given to ``__init__``.

        Parameters
        ----------
        deep : bool, default True
            Also list, as ``name__sub``, the parameters of any parameter that is
            itself an estimator (none is, today); as in scikit-learn.

        Returns
        -------
        dict
            Parameter name to value, in the order of ``__init__``.
        """
        out: dict[str, Any] = {}
        for name in self._get_param_names():
            value = getattr(self, name)
            if deep and hasattr(value, "get_params") and not isinstance(value, type):
                out.update((f"{name}__{key}", sub) for key, sub in value.get_params().items())
            out[name] = value
        return out

    def set_params(self, **params: Any) -> GNG2D:
        """Set parameters by name, as scikit-learn's ``set_params`` does; returns ``self``.

        Values are checked by :meth:`fit`, as those given to ``__init__`` are.

        Raises
        ------
        ParameterError
            For a name that is no parameter, listing the valid ones.
        """
        valid = self.get_params(deep=True)
        nested: dict[str, dict[str, Any]] = {}
        for key, value in params.items():
            name, delim, sub = key.partition("__")
            if name not in valid:
                raise ParameterError(
                    f"unknown GNG2D parameter {name!r}; the valid parameters are: "
                    f"{', '.join(self._get_param_names())}"
                )
            if delim:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
                valid[name] = value
        for name, sub_params in nested.items():
            valid[name].set_params(**sub_params)
        return self

    def __getattr__(self, name: str) -> Any:
        # Called only when normal lookup fails: a learned attribute missing
        # means fit has not run. NotFittedError is an AttributeError, so
        # hasattr() answers False, as scikit-learn's checks expect.
        if name in _FITTED_ATTRIBUTES:
            raise NotFittedError(
                f"this GNG2D is not fitted yet, so it has no {name}: call fit(X) first"
            )
        return object.__getattribute__(self, name)  # the usual AttributeError

    def __sklearn_is_fitted__(self) -> bool:
        """Whether :meth:`fit` has run (read by ``sklearn.utils.validation.check_is_fitted``)."""
        return "nodes_" in vars(self)

    def __sklearn_tags__(self) -> Any:
        """The scikit-learn tags of an unsupervised estimator (read by scikit-learn >= 1.6 only)."""
        # Imported here: scikit-learn is optional, and only its own code calls this.
        from sklearn.utils import Tags, TargetTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False))

    def _require_fitted(self, method: str) -> None:
        if not self.__sklearn_is_fitted__():
            raise NotFittedError(f"this GNG2D is not fitted yet: call fit(X) before {method}")

    # ------------------------------------------------------------------ checks
    def _fit_input(self, X: ArrayLike, y: Any, sample_weight: ArrayLike | None, weights: ArrayLike | None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """The points and weights ``fit`` trains on, checked with the parameters; ParameterError if not."""
        if y is not None:
            shape = getattr(y, "shape", None)
            got = f"an array of shape {tuple(shape)}" if shape is not None else f"a {type(y).__name__}"
            raise ParameterError(
                f"GNG2D.fit takes no target: y must be None (it is unused), got {got}; "
                "pass point weights by name, fit(X, sample_weight=w)"
            )
        if weights is not None:
            if sample_weight is not None:
                raise ParameterError(
                    "fit got both sample_weight and weights (its alias); give the point weights once, "
                    "as sample_weight"
                )
            sample_weight = weights
        self._check_params()
        pts = as_points(X)
        w = as_weights(sample_weight, len(pts))
        m = int(self.n_nodes)
        candidates = pts if w is None else pts[w > 0]
        if not has_more_distinct(candidates, m):
            n_distinct = count_distinct(candidates)
            what = "distinct points" if w is None else "distinct points with positive weight"
            raise ParameterError(
                f"n_nodes must be smaller than the number of {what} ({n_distinct}), got {m}; "
                "ask for fewer nodes"
            )
        return pts, w

    def _start_nodes(self, pts: NDArray[np.float64], w: NDArray[np.float64] | None, m: int,
                     rng: np.random.Generator) -> NDArray[np.float64]:
        """The nodes training starts from, as ``init`` says (drawn from ``rng`` first, before the signals)."""
        if self.init == "spread":
            return np.ascontiguousarray(pts[spread_start(pts, w, m, rng)], dtype=np.float64)
        if self.init == "sample":
            p = None if w is None else w / w.sum()
            start = rng.choice(len(pts), size=m, replace=False, p=p)
            return np.ascontiguousarray(pts[start], dtype=np.float64)
        lo = pts.min(axis=0)
        hi = pts.max(axis=0)
        return lo + rng.random((m, 2)) * (hi - lo)

    def _check_params(self) -> None:
        # Always, even inside a checked call: a planning use trains with counts it works out itself (the Wi-Fi
        # search doubles from 3), which no outer check has seen.
        check_gng_values(self.get_params())

    # --------------------------------------------------------------------- fit
    def fit(
        self,
        X: ArrayLike,
        y: None = None,
        *,
        sample_weight: ArrayLike | None = None,
        weights: ArrayLike | None = None,
    ) -> GNG2D:
        """Learn ``n_nodes`` node positions from the points ``X``.

        Parameters
        ----------
        X : array-like of shape (N, 2)
            The points: finite coordinates in a projected CRS (metres).
        y : None
            Unused: GNG2D learns no target; the argument is there for
            scikit-learn's ``fit(X, y)``. It must be None. Before this
            signature the second positional argument was the weights, so
            ``fit(X, w)`` is refused rather than silently trained unweighted:
            write ``fit(X, sample_weight=w)``.
        sample_weight : array-like of shape (N,), optional
            Non-negative importance of each point. Signals and relocations
            draw points with probability proportional to it (and ``init``
            uses it as described there).
        weights : array-like of shape (N,), optional
            Alias of ``sample_weight`` (its earlier name); give one of the two.

        Returns
        -------
        GNG2D
            ``self``, fitted.

        Raises
        ------
        ParameterError
            For a ``y`` that is not None, for both ``sample_weight`` and
            ``weights``, or for a bad parameter.
        DataError
            For unusable points or weights.
        """
        pts, w = self._fit_input(X, y, sample_weight, weights)
        # The kernels only read the points: always a read-only view, so that they compile once for a mesh's
        # (read-only) vertices and a caller's own array alike.
        pts = pts.view()
        pts.setflags(write=False)
        m = int(self.n_nodes)
        rng = np.random.default_rng(self.random_state)
        # "auto" stops early only before a polish, and only under the constant schedule (a decay needs the length
        # in advance); elsewhere it is the fixed default, as measured best (urbangng.gng._budget).
        auto = self.n_iter == "auto" and self.schedule == "constant" and int(self.lloyd_iter) > 0
        n_iter = int(self.n_iter) if self.n_iter not in (None, "auto") else CEILING_PER_NODE * m
        epoch_length = int(self.epoch_length) if self.epoch_length is not None else 100 * m
        n_epochs = math.ceil(n_iter / epoch_length)  # within MAX_EPOCHS and the memory: checked above

        if w is not None:
            w = w / w.max()  # the sums below cannot overflow, whatever the weights' scale
        prob, alias = _sampling.build_alias_table(w) if w is not None else (np.empty(0), np.empty(0, np.int64))
        table = _sampling.draw_table(prob, alias)

        with stage("initial nodes"):
            nodes = self._start_nodes(pts, w, m, rng)
        signal_rng = training.xoshiro_state(rng)
        relocation_rng = training.xoshiro_state(rng)
        watch = ConvergenceWatch(pts, w, floor_signals(m, int(self.lloyd_iter)), rng, epoch_length) if auto else None

        local_counter = np.zeros(m, np.int64)
        qe_sum = np.zeros(n_epochs, np.float64)
        # The kernel writes relocated[epoch] for every epoch but the last.
        relocated = np.zeros(n_epochs, np.int64)
        ratio = 1.0 if self.schedule == "constant" else float(self.final_step_ratio)

        grid = SearchGrid(pts, prob, alias)
        grid.rebuild(nodes)
        n_refills = np.zeros(1, np.int64)
        threads = training.threads_for(self.n_jobs)
        batch = min(m, training.BATCH_SIGNALS)

        def train(t_start: int, t_stop: int, horizon: int) -> None:
            # horizon: the signal that ends training as far as the kernel knows (no relocation after it).
            args = (pts, table, nodes, local_counter, grid.tuple, signal_rng, relocation_rng,
                    t_start, t_stop, horizon, epoch_length, float(self.eps_winner), float(self.eps_neighbor),
                    ratio, qe_sum, relocated, n_refills)
            if threads is None:
                _kernels.train_segment(*args)
                return
            before = numba.get_num_threads()
            numba.set_num_threads(threads)
            try:
                _kernels.train_segment_batched(*args, batch)
            finally:
                numba.set_num_threads(before)

        def settled(t: int) -> bool:
            # An auto budget's epoch end: stop here, or relocate the dead as the kernel would have.
            if watch.settled(nodes, t) or t >= n_iter:
                return True
            _kernels.relocate_at_epoch_end(pts, table, local_counter, grid.tuple, relocation_rng, nodes,
                                           relocated, n_refills, t // epoch_length - 1)
            return False

        # An empty segment compiles the kernel (or loads it from the cache)
        # before the progress bar starts, so the bar never counts compile time
        # as training.
        train(0, 0, n_iter)
        n_iter = training.in_segments(train, n_iter, 4 * m, lambda: grid.rebuild(nodes), self.progress,
                              epoch_end=(epoch_length, settled) if auto else None)
        n_epochs = math.ceil(n_iter / epoch_length)
        with stage("polish") if self.lloyd_iter else contextlib.nullcontext():
            n_lloyd = lloyd_polish(pts, w, nodes, int(self.lloyd_iter))

        counts = np.full(n_epochs, epoch_length, np.float64)
        counts[-1] = n_iter - (n_epochs - 1) * epoch_length
        self.nodes_ = nodes
        self.local_counter_ = local_counter
        self.n_relocated_ = relocated[: n_epochs - 1].copy()
        self.n_dead_ = int(np.count_nonzero(local_counter == 0))
        self.history_ = qe_sum[:n_epochs] / counts
        self.sample_error_ = np.asarray(watch.errors if watch is not None else [], np.float64)
        self.converged_ = bool(watch is not None and n_iter < CEILING_PER_NODE * m)
        self.n_iter_ = n_iter
        self.epoch_length_ = epoch_length
        self.n_epochs_ = n_epochs
        self.n_grid_refills_ = int(n_refills[0])
        self.n_lloyd_iter_ = n_lloyd
        log.info(
            "GNG2D: %d nodes from %d points, %d signals in %d epochs%s; %d relocations; last-epoch QE %.4g",
            m, len(pts), n_iter, n_epochs, " (auto: converged)" if self.converged_ else "",
            int(self.n_relocated_.sum()), self.history_[-1],
        )
        return self

    def predict(self, points: ArrayLike) -> NDArray[np.int64]:
        """Index of the nearest learned node of each point (KD-tree query).

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
        self._require_fitted("predict")
        pts = as_points(points, min_points=1)
        _, idx = query_on_every_core(cKDTree(self.nodes_), pts)
        return idx.astype(np.int64)

    def quantization_error(self, points: ArrayLike) -> float:
        """Mean squared distance from ``points`` to their nearest node (units²).

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
        self._require_fitted("quantization_error")
        pts = as_points(points, min_points=1)
        d, _ = query_on_every_core(cKDTree(self.nodes_), pts)
        return float(np.mean(d * d))


def check_gng_parameters(n_nodes: int, *, count_name: str = "n_nodes", **params: Any) -> None:
    """Check every :class:`GNG2D` parameter without the data; raise ParameterError on the first bad one.

    Takes the keywords of :class:`GNG2D` (its defaults for those not given),
    checked by their declarations (:data:`urbangng.gng.parameters.GNG_CONSTRAINTS`)
    and against the memory (:func:`urbangng.gng.parameters.check_gng_values`).
    What needs the points (``n_nodes`` below their number of distinct points)
    is checked by :meth:`GNG2D.fit`. ``count_name`` is what the caller calls
    the node count (``n_points`` for hot points), for the messages.

    Raises
    ------
    ParameterError
        Naming the parameter, its value and what it must be.
    TypeError
        A keyword that is no GNG2D parameter.
    """
    bound = inspect.signature(GNG2D).bind(n_nodes, **params)
    bound.apply_defaults()
    check_gng_values(dict(bound.arguments), count_name)
