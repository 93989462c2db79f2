"""The GNG2D estimator: the training phase of Martínez, Oliver, Tortosa and Vicent.

The reconstruction phase lives in :mod:`urbangng.reconstruction`; this module only
learns node positions from points.
"""

from __future__ import annotations

import inspect
import logging
import math
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from urbangng import resources
from urbangng._errors import NotFittedError, ParameterError
from urbangng._validation import (
    as_points,
    as_weights,
    check_choice,
    check_flag,
    check_integer,
    check_number,
    check_seed,
    count_distinct,
    has_more_distinct,
)
from urbangng.gng import _kernels
from urbangng.gng.lloyd import lloyd_polish
from urbangng.safefiles import query_on_every_core

__all__ = ["GNG2D", "check_gng_parameters"]

log = logging.getLogger(__name__)

#: Signals per training segment handed to the kernel between progress updates.
_SEGMENT = 1 << 20
#: Largest batch of the batch-synchronous mode (``n_jobs > 1``); a batch is
#: ``min(n_nodes, this)`` signals, so a batch never holds more signals than
#: there are nodes to share them.
_BATCH_SIGNALS = 1024
#: Grid sizes tried when the search grid is (re)built, in cells per node.
_CELLS_PER_NODE = (0.5, 1.0, 2.0, 4.0, 8.0)
#: Grids with more cells than this are tried only when no smaller one is: the
#: cell starts and hints (8 bytes a cell) are read at random, and once they
#: outgrow a core's L2 cache (2 MiB here) every row swept is a cache miss.
#: The probe counts rows and slots, not misses: at 100,000 nodes it preferred 8
#: cells per node, which trained at half the speed of 1 cell per node.
_CACHE_CELLS = 1 << 17
#: How far (in cell sides) a node may drift outside its cell before it is
#: refiled. Refiling one node costs O(cells crossed), so a thin skin, which
#: keeps the searched squares small, pays (benchmarks/README.md).
_SKIN = 0.1
#: Upper bound on grid cells (start, count and hint arrays: 96 MiB at this size).
_MAX_CELLS = 1 << 22
#: Most epochs one fit may have (per-epoch statistics are kept in memory).
_MAX_EPOCHS = 1_000_000
#: Largest budget: the kernels count signals in int64.
_MAX_SIGNALS = 1 << 62
#: Most nodes: the search packs node ids into the low 25 mantissa bits of a
#: squared distance, and its exactness margin (1e-8) covers no more bits.
_MAX_NODES = 1 << 25
#: Signals used to measure the cost of a candidate grid.
_PROBE_QUERIES = 2048
#: What fit learns: reading one of these before fit raises NotFittedError.
_FITTED_ATTRIBUTES = frozenset({
    "nodes_", "local_counter_", "n_relocated_", "n_dead_", "history_",
    "n_iter_", "epoch_length_", "n_epochs_", "n_grid_refills_", "n_lloyd_iter_",
})
#: Most Lloyd iterations of the polish: each costs one query of every point.
#: The most Lloyd iterations a polish may run (``lloyd_iter``).
MAX_LLOYD_ITER = 10_000


def check_gng_parameters(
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
    count_name: str = "n_nodes",
) -> None:
    """Check every :class:`GNG2D` parameter without the data; raise ParameterError on the first bad one.

    Takes the keywords of :class:`GNG2D`. Besides each value's type and range,
    the training budget is checked against memory: the number of epochs,
    ``ceil(n_iter / epoch_length)`` with the defaults resolved from
    ``n_nodes``, is at most 1,000,000, and their per-epoch statistics
    (:data:`urbangng.resources.EPOCH_BYTES` each) must fit the memory
    available. What needs the points (``n_nodes`` below their number of
    distinct points) is checked by :meth:`GNG2D.fit`.

    Parameters
    ----------
    n_nodes, eps_winner, eps_neighbor, epoch_length, n_iter, init, schedule, final_step_ratio, random_state
        As for :class:`GNG2D` (types, defaults and ranges there).
    progress, n_jobs, lloyd_iter
        As for :class:`GNG2D` (types, defaults and ranges there).
    count_name : str, default "n_nodes"
        What the caller calls the node count (``n_points`` for hot points), for
        the messages.

    Raises
    ------
    ParameterError
        Naming the parameter, its value and what it must be.
    """
    m = check_integer(count_name, n_nodes, low=3, high=_MAX_NODES)
    check_number("eps_winner", eps_winner, low=0.0, high=1.0, low_open=True)
    check_number("eps_neighbor", eps_neighbor, low=0.0, high=1.0, low_open=True)
    if eps_neighbor > eps_winner:
        raise ParameterError(
            f"eps_neighbor ({eps_neighbor!r}) must not exceed eps_winner ({eps_winner!r}): "
            "the winner is meant to move the most"
        )
    for name, value in (("epoch_length", epoch_length), ("n_iter", n_iter)):
        check_integer(name, value, low=1, high=_MAX_SIGNALS, none=True,
                      what="a positive integer (signals) up to 2**62, or None")
    check_choice("init", init, ("sample", "spread", "uniform"))
    check_choice("schedule", schedule, ("constant", "exponential"))
    check_number("final_step_ratio", final_step_ratio, low=0.0, high=1.0, low_open=True)
    check_seed("random_state", random_state)
    check_flag("progress", progress)
    if n_jobs != -1:
        check_integer("n_jobs", n_jobs, low=1, none=True,
                      what="a positive integer, -1 (every core) or None (1)")
    check_integer("lloyd_iter", lloyd_iter, low=0, high=MAX_LLOYD_ITER,
                  what=f"an integer from 0 (no polish, the paper) to {MAX_LLOYD_ITER:,}")
    total = int(n_iter) if n_iter is not None else 3000 * m
    length = int(epoch_length) if epoch_length is not None else 100 * m
    n_epochs = -(-total // length)
    if n_epochs > _MAX_EPOCHS:
        raise ParameterError(
            f"n_iter / epoch_length gives {n_epochs:,} epochs, more than {_MAX_EPOCHS:,}; "
            f"use a longer epoch_length (each epoch ends with an O(n_nodes) dead-node check)"
        )
    resources.require_memory(
        n_epochs * resources.EPOCH_BYTES,
        subject=f"n_iter / epoch_length gives {n_epochs:,} epochs of training statistics",
        fix=f"use a longer epoch_length (at least {-(-total // max(_epochs_that_fit(), 1)):,} signals)",
    )


def _epochs_that_fit() -> int:
    return int(resources.memory_budget() // resources.EPOCH_BYTES)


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
    n_iter : int or None, default None
        Total signals It, an integer from 1 to 2**62, default None for
        ``3000 * n_nodes``. That is thirty epochs of the default length and
        about three thousand wins per node. Measured:
        within 1% of the converged error on the bundled samples and 1.3-1.4%
        on synthetic cities; ``1000 * n_nodes`` is within 1-3.5% in a third of
        the time, ``10_000 * n_nodes`` within 0.2% (docs/parameters.md).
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
        0.5% of serial training, but on a two-core virtual machine shared
        with other work the mode ran slower than serial (every batch waits
        for both threads); it pays only where cores are idle
        (benchmarks/README.md).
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
        The budget actually used (defaults resolved).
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
    def _check_params(self) -> None:
        check_gng_parameters(
            self.n_nodes, eps_winner=self.eps_winner, eps_neighbor=self.eps_neighbor,
            epoch_length=self.epoch_length, n_iter=self.n_iter, init=self.init, schedule=self.schedule,
            final_step_ratio=self.final_step_ratio, random_state=self.random_state, progress=self.progress,
            n_jobs=self.n_jobs, lloyd_iter=self.lloyd_iter,
        )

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
        rng = np.random.default_rng(self.random_state)
        n_iter = int(self.n_iter) if self.n_iter is not None else 3000 * m
        epoch_length = int(self.epoch_length) if self.epoch_length is not None else 100 * m
        n_epochs = math.ceil(n_iter / epoch_length)  # within _MAX_EPOCHS and the memory: checked above

        if w is None:
            prob = np.empty(0, np.float64)
            alias = np.empty(0, np.int64)
        else:
            w = w / w.max()  # the sums below cannot overflow, whatever the weights' scale
            prob, alias = _kernels.build_alias_table(w)
        table = _kernels.draw_table(prob, alias)

        if self.init == "spread":
            nodes = np.ascontiguousarray(pts[_spread_start(pts, w, m, rng)], dtype=np.float64)
        elif self.init == "sample":
            p = None if w is None else w / w.sum()
            start = rng.choice(len(pts), size=m, replace=False, p=p)
            nodes = np.ascontiguousarray(pts[start], dtype=np.float64)
        else:
            lo = pts.min(axis=0)
            hi = pts.max(axis=0)
            nodes = lo + rng.random((m, 2)) * (hi - lo)
        signal_rng = _xoshiro_state(rng)
        relocation_rng = _xoshiro_state(rng)

        local_counter = np.zeros(m, np.int64)
        qe_sum = np.zeros(n_epochs, np.float64)
        n_relocated = np.zeros(max(n_epochs - 1, 0), np.int64)
        # The kernel writes n_relocated[epoch] for every epoch but the last.
        relocated_buf = np.zeros(n_epochs, np.int64)
        ratio = 1.0 if self.schedule == "constant" else float(self.final_step_ratio)

        grid = _SearchGrid(pts, prob, alias)
        grid.rebuild(nodes)
        n_refills = np.zeros(1, np.int64)
        threads = _threads(self.n_jobs)
        batch = min(m, _BATCH_SIGNALS)

        def train(t_start: int, t_stop: int) -> None:
            args = (pts, table, nodes, local_counter, grid.tuple, signal_rng, relocation_rng,
                    t_start, t_stop, n_iter, epoch_length, float(self.eps_winner), float(self.eps_neighbor),
                    ratio, qe_sum, relocated_buf, n_refills)
            if threads is None:
                _kernels.train_segment(*args)
                return
            before = numba.get_num_threads()
            numba.set_num_threads(threads)
            try:
                _kernels.train_segment_batched(*args, batch)
            finally:
                numba.set_num_threads(before)

        # An empty segment compiles the kernel (or loads it from the cache)
        # before the progress bar starts, so the bar never counts compile time
        # as training.
        train(0, 0)
        bar = _progress_bar(n_iter, self.progress)
        t = 0
        next_rebuild = 4 * m
        try:
            while t < n_iter:
                if t >= next_rebuild:
                    grid.rebuild(nodes)
                    # The node distribution changes fastest at the start: re-choose
                    # the grid at geometrically spaced signal counts.
                    next_rebuild = 2 * next_rebuild
                stop = min(n_iter, t + _SEGMENT, next_rebuild)
                train(t, stop)
                if bar is not None:
                    bar.update(stop - t)
                t = stop
        finally:
            if bar is not None:
                bar.close()
        n_relocated[:] = relocated_buf[: n_epochs - 1]
        n_lloyd = lloyd_polish(pts, w, nodes, int(self.lloyd_iter))

        counts = np.full(n_epochs, epoch_length, np.float64)
        counts[-1] = n_iter - (n_epochs - 1) * epoch_length
        self.nodes_ = nodes
        self.local_counter_ = local_counter
        self.n_relocated_ = n_relocated
        self.n_dead_ = int(np.count_nonzero(local_counter == 0))
        self.history_ = qe_sum / counts
        self.n_iter_ = n_iter
        self.epoch_length_ = epoch_length
        self.n_epochs_ = n_epochs
        self.n_grid_refills_ = int(n_refills[0])
        self.n_lloyd_iter_ = n_lloyd
        log.info(
            "GNG2D: %d nodes from %d points, %d signals in %d epochs; %d relocations; "
            "last-epoch QE %.4g",
            m, len(pts), n_iter, n_epochs, int(n_relocated.sum()), self.history_[-1],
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


class _SearchGrid:
    """The cell list of the three-nearest search, resized to the nodes it holds.

    The resolution is chosen by measurement: for each candidate size the search is
    run on a fixed sample of signals and the cheapest grid (fewest rows swept and
    slots examined) wins, among the sizes whose cell arrays fit a core's cache
    (``_CACHE_CELLS``) when there are any. Clustered cities get the resolution
    their dense centre needs without a hand-tuned constant. The grid never
    changes which nodes are found, only how fast.
    """

    def __init__(self, points: NDArray[np.float64], prob: NDArray, alias: NDArray) -> None:
        # Column by column: a reduction along axis 0 of an (N, 2) array is
        # several times slower than two over contiguous columns' strides.
        lo = np.array([points[:, 0].min(), points[:, 1].min()])
        hi = np.array([points[:, 0].max(), points[:, 1].max()])
        span = np.maximum(hi - lo, 1e-9 * max(1.0, float(np.abs(np.concatenate([lo, hi])).max())))
        margin = 1e-6 * span
        self._lo = lo - margin
        self._span = span + 2 * margin
        # Fixed probe signals (seeded apart from the user's stream: the grid only
        # affects speed, never results).
        probe_rng = np.random.default_rng(0x5EED)
        idx = probe_rng.integers(0, len(points), _PROBE_QUERIES)
        if prob.shape[0]:  # weighted: the same alias draw as the signals
            coin = probe_rng.random(_PROBE_QUERIES)
            idx = np.where(coin < prob[idx], idx, alias[idx])
        self._probe = np.ascontiguousarray(points[idx])

    def _geometry(self, n_cells: float) -> tuple[float, int, int]:
        w, h = float(self._span[0]), float(self._span[1])
        cell = math.sqrt(w * h / max(n_cells, 1.0))
        cell = max(cell, w / 4096.0, h / 4096.0)  # keep each side <= 4096 cells
        gx = max(1, math.ceil(w / cell))
        gy = max(1, math.ceil(h / cell))
        return cell, gx, gy

    def rebuild(self, nodes: NDArray[np.float64]) -> None:
        """Choose the cheapest grid for the current nodes and file them in it."""
        m = nodes.shape[0]
        best = None
        sizes = [c for c in _CELLS_PER_NODE if c * m <= _CACHE_CELLS] or [_CELLS_PER_NODE[0]]
        for per_node in sizes:
            cell, gx, gy = self._geometry(min(per_node * m, _MAX_CELLS))
            grid = _kernels.new_grid(m, self._lo[0], self._lo[1], cell, gx, gy, _SKIN)
            cost = _kernels.probe_cost(self._probe, nodes, grid)
            if best is None or cost < best[0]:
                best = (cost, grid)
        self.tuple = best[1]
        _kernels.probe_cost(self._probe[:0], nodes, self.tuple)  # refile in the chosen grid
        log.debug("search grid %d x %d cells, probe cost %.1f", self.tuple[3], self.tuple[4], best[0])


def _threads(n_jobs: int | None) -> int | None:
    """Threads of the batch-synchronous mode for ``n_jobs``, or None for serial training.

    The mode follows ``n_jobs`` alone; the thread count (at most numba's, the
    machine's cores by default) only sets the speed, never the result.
    """
    if n_jobs is None or n_jobs == 1:
        return None
    most = numba.config.NUMBA_NUM_THREADS
    return most if n_jobs == -1 else min(int(n_jobs), most)


def _xoshiro_state(rng: np.random.Generator) -> NDArray[np.uint64]:
    """A fresh xoshiro256** state drawn from ``rng`` (never the all-zero state)."""
    state = rng.integers(0, np.iinfo(np.uint64).max, size=4, dtype=np.uint64, endpoint=True)
    if not state.any():
        state[0] = 1
    return state


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="GNG2D training", unit="signal", unit_scale=True)


#: Neighbours counted for the local point density of ``init="spread"``.
_SPREAD_NEIGHBOURS = 8
#: Points per node of the subsample on which ``init="spread"`` estimates the
#: local density (all points when there are fewer).
_SPREAD_SAMPLE_PER_NODE = 32


def _spread_start(
    pts: NDArray[np.float64], w: NDArray[np.float64] | None, m: int, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Indices of ``m`` distinct start points whose density is ~ sqrt(signal density).

    The local density of points near point i is about k / (pi r_i^2), with r_i
    the distance to its k-th nearest neighbour. Drawing i with probability
    proportional to r_i * sqrt(w_i) therefore places start nodes with density
    proportional to the square root of the signal density: the density of a
    quantizer with the least mean squared error in the plane (Zador/Gersho).
    Online training moves nodes only locally, so starting there rather than at
    density-proportional samples avoids a local optimum with too many nodes in
    the dense districts.

    With more than ``32 * m`` points (with positive weight), r_i is measured in
    a uniform subsample of ``32 * m`` of them, drawn from ``rng``, and the start
    points are drawn from that subsample. A uniform subsample thins the density
    everywhere by the same factor, so r_i grows by the same factor everywhere
    and the drawing probabilities keep their proportions; the density is then
    resolved at about a thirtieth of a node's share of the points, finer than
    the start needs, and the start costs O(m log m) instead of a neighbour
    query over every point.
    """
    eligible = len(pts) if w is None else int(np.count_nonzero(w > 0))
    size = _SPREAD_SAMPLE_PER_NODE * m
    if eligible > size:
        pool = len(pts) if w is None else np.flatnonzero(w > 0)  # choice(n) draws as choice(arange(n))
        sample = np.sort(rng.choice(pool, size=size, replace=False))
    else:
        sample = np.arange(len(pts))
    sub = pts[sample]
    k = min(_SPREAD_NEIGHBOURS, len(sub) - 1)
    dist, _ = query_on_every_core(cKDTree(sub), sub, k=k + 1)
    r = dist[:, -1]
    r = np.where(r > 0, r, r[r > 0].min() if (r > 0).any() else 1.0)
    score = r if w is None else r * np.sqrt(w[sample])
    return sample[rng.choice(len(sample), size=m, replace=False, p=score / score.sum())]
