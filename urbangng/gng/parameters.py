"""GNG2D's limits and the check of its parameters, before any work."""

from __future__ import annotations

from typing import Any

from urbangng._errors import ParameterError
from urbangng._support import resources
from urbangng._support.constraints import Choice, Flag, Number, Rule, Seed
from urbangng._support.validation import check_integer
from urbangng.gng._budget import CEILING_PER_NODE

__all__ = ["GNG_CONSTRAINTS", "MAX_EPOCHS", "MAX_LLOYD_ITER", "MAX_NODES", "MAX_SIGNALS", "check_gng_values"]


#: Most epochs one fit may have (per-epoch statistics are kept in memory).
MAX_EPOCHS = 1_000_000


#: Largest budget: the kernels count signals in int64.
MAX_SIGNALS = 1 << 62


#: Most nodes: the search packs node ids into the low 25 mantissa bits of a
#: squared distance, and its exactness margin (1e-8) covers no more bits.
MAX_NODES = 1 << 25


#: The most Lloyd iterations a polish may run (``lloyd_iter``): each costs one query of every point.
MAX_LLOYD_ITER = 10_000


def _n_jobs(name: str, value: Any) -> None:
    if value != -1:
        check_integer(name, value, low=1, none=True, what="a positive integer, -1 (every core) or None (1)")


#: What each :class:`GNG2D` parameter may be, declared once: :meth:`GNG2D.fit` checks them, and the registry of
#: planning uses reads their types and ranges from here. The node count is checked by :func:`check_gng_values`.
GNG_CONSTRAINTS: dict[str, Any] = {
    "eps_winner": Number(float, low=0.0, high=1.0, low_open=True),
    "eps_neighbor": Number(float, low=0.0, high=1.0, low_open=True),
    "epoch_length": Number(int, low=1, high=MAX_SIGNALS, none=True,
                           what="a positive integer (signals) up to 2**62, or None"),
    "n_iter": Number(int, low=1, high=MAX_SIGNALS, none=True, words=("auto",),
                     what="a positive integer (signals) up to 2**62, 'auto' (until converged) or None"),
    "init": Choice(("spread", "sample", "uniform"), what="'sample', 'spread' or 'uniform'"),
    "schedule": Choice(("constant", "exponential")),
    "final_step_ratio": Number(float, low=0.0, high=1.0, low_open=True),
    "random_state": Seed(),
    "progress": Flag(),
    "n_jobs": Rule(_n_jobs, int),
    "lloyd_iter": Number(int, low=0, high=MAX_LLOYD_ITER,
                         what=f"an integer from 0 (no polish, the paper) to {MAX_LLOYD_ITER:,}"),
}


def check_gng_values(values: dict[str, Any], count_name: str = "n_nodes") -> None:
    """Check every :class:`GNG2D` parameter in ``values`` (each by name, defaults filled in); ParameterError if not.

    Besides each value's type and range (:data:`GNG_CONSTRAINTS`), the
    training budget is checked against memory: the number of epochs,
    ``ceil(n_iter / epoch_length)`` with the defaults resolved from
    ``n_nodes``, is at most 1,000,000, and their per-epoch statistics
    (:data:`urbangng._support.resources.EPOCH_BYTES` each) must fit the memory
    available. ``count_name`` is what the caller calls the node count
    (``n_points`` for hot points), for the messages.
    """
    n_nodes, n_iter, epoch_length = values["n_nodes"], values["n_iter"], values["epoch_length"]
    m = check_integer(count_name, n_nodes, low=3, high=MAX_NODES)
    for name in ("eps_winner", "eps_neighbor"):
        GNG_CONSTRAINTS[name].check(name, values[name])
    if values["eps_neighbor"] > values["eps_winner"]:
        raise ParameterError(
            f"eps_neighbor ({values['eps_neighbor']!r}) must not exceed eps_winner ({values['eps_winner']!r}): "
            "the winner is meant to move the most"
        )
    for name, constraint in GNG_CONSTRAINTS.items():
        if name not in ("eps_winner", "eps_neighbor"):
            constraint.check(name, values[name])
    total = int(n_iter) if n_iter not in (None, "auto") else CEILING_PER_NODE * m
    length = int(epoch_length) if epoch_length is not None else 100 * m
    n_epochs = -(-total // length)
    if n_epochs > MAX_EPOCHS:
        raise ParameterError(
            f"n_iter / epoch_length gives {n_epochs:,} epochs, more than {MAX_EPOCHS:,}; "
            f"use a longer epoch_length (each epoch ends with an O(n_nodes) dead-node check)"
        )
    resources.require_memory(
        n_epochs * resources.EPOCH_BYTES,
        subject=f"n_iter / epoch_length gives {n_epochs:,} epochs of training statistics",
        fix=f"use a longer epoch_length (at least {-(-total // max(epochs_that_fit(), 1)):,} signals)",
    )


def epochs_that_fit() -> int:
    return int(resources.memory_budget() // resources.EPOCH_BYTES)
