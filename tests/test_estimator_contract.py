"""GNG2D keeps the scikit-learn estimator contract: parameters, clone, repr, fit's signature, fitted state."""

from __future__ import annotations

import inspect
import pickle

import numpy as np
import pytest
from reference_gng import reference_fit

import urbangng
from urbangng import GNG2D, NotFittedError, ParameterError, UrbanGNGError
from urbangng.gng.estimator import check_gng_parameters

INIT_PARAMETERS = [name for name in inspect.signature(GNG2D).parameters]
FITTED = ["nodes_", "local_counter_", "n_relocated_", "n_dead_", "history_", "n_iter_", "epoch_length_",
          "n_epochs_", "n_grid_refills_"]
#: A non-default value for every parameter, so that a parameter dropped anywhere shows.
PLAIN = dict(n_nodes=12, eps_winner=0.2, eps_neighbor=0.01, epoch_length=300, n_iter=900, init="sample",
             schedule="exponential", final_step_ratio=0.05, random_state=7, progress=False, n_jobs=1,
             lloyd_iter=2)


@pytest.fixture
def points():
    return np.random.default_rng(0).random((400, 2)) * 100.0


def test_the_plain_parameter_set_covers_every_init_parameter():
    assert sorted(PLAIN) == sorted(INIT_PARAMETERS)


def test_get_params_lists_exactly_the_init_parameters_in_their_order():
    gng = GNG2D(**PLAIN)
    assert list(gng.get_params()) == INIT_PARAMETERS
    assert gng.get_params() == PLAIN
    assert gng.get_params(deep=False) == gng.get_params(deep=True)


def test_set_params_round_trips_and_returns_the_estimator():
    gng = GNG2D(5)
    assert gng.set_params(**PLAIN) is gng
    assert gng.get_params() == PLAIN
    assert gng.set_params() is gng and gng.get_params() == PLAIN


def test_set_params_of_an_unknown_name_names_it_and_the_valid_ones():
    gng = GNG2D(5)
    with pytest.raises(ParameterError, match="unknown GNG2D parameter 'n_node'; the valid parameters are: "
                                             "n_nodes, eps_winner, eps_neighbor"):
        gng.set_params(n_node=10)
    assert gng.n_nodes == 5 and not hasattr(gng, "n_node")


def test_clone_gives_equal_parameters_and_an_unfitted_copy(points):
    base = pytest.importorskip("sklearn.base")
    gng = GNG2D(**PLAIN).fit(points)
    copy = base.clone(gng)
    assert copy is not gng and type(copy) is GNG2D
    assert copy.get_params() == gng.get_params()
    assert hasattr(gng, "nodes_") and not hasattr(copy, "nodes_")
    np.testing.assert_array_equal(copy.fit(points).nodes_, gng.nodes_)


def test_clone_copies_a_generator_seed_in_its_state(points):
    base = pytest.importorskip("sklearn.base")
    gng = GNG2D(12, n_iter=900, random_state=np.random.default_rng(3))
    copy = base.clone(gng)
    assert copy.random_state is not gng.random_state
    np.testing.assert_array_equal(copy.fit(points).nodes_, gng.fit(points).nodes_)


def test_repr_shows_every_parameter_in_init_order():
    text = repr(GNG2D(**PLAIN))
    positions = [text.index(f"{name}=") for name in INIT_PARAMETERS]
    assert positions == sorted(positions)
    assert "final_step_ratio=0.05" in text and "random_state=7" in text and "progress=False" in text


@pytest.mark.parametrize("params", [PLAIN, dict(n_nodes=3)], ids=["every-parameter-set", "defaults"])
def test_repr_evaluates_back_to_an_estimator_with_equal_parameters(params):
    gng = GNG2D(**params)
    again = eval(repr(gng), {"GNG2D": GNG2D})
    assert again.get_params() == gng.get_params()


def test_repr_of_a_generator_seed_stays_readable():
    text = repr(GNG2D(5, random_state=np.random.default_rng(0)))
    assert text.startswith("GNG2D(n_nodes=5, ") and "random_state=Generator(PCG64)" in text


def test_sample_weight_trains_bit_for_bit_as_the_weights_alias_and_the_reference(points):
    w = np.random.default_rng(1).gamma(2.0, size=len(points))
    params = dict(n_nodes=15, eps_winner=0.05, eps_neighbor=0.005, epoch_length=400, n_iter=3000)
    new = GNG2D(random_state=5, **params).fit(points, sample_weight=w)
    alias = GNG2D(random_state=5, **params).fit(points, weights=w)
    ref = reference_fit(points, w, final_step_ratio=1.0, random_state=5, **params)
    for name in ("nodes_", "local_counter_", "n_relocated_", "history_"):
        np.testing.assert_array_equal(getattr(new, name), getattr(alias, name))
    np.testing.assert_array_equal(new.nodes_, ref["nodes"])
    unweighted = GNG2D(random_state=5, **params).fit(points)
    assert not np.array_equal(new.nodes_, unweighted.nodes_)  # the weights really were used


def test_sample_weight_and_its_weights_alias_together_are_refused(points):
    w = np.ones(len(points))
    with pytest.raises(ParameterError, match="both sample_weight and weights"):
        GNG2D(5).fit(points, sample_weight=w, weights=w)


def test_y_none_is_ignored_however_it_is_passed(points):
    plain = GNG2D(10, n_iter=500, random_state=0).fit(points).nodes_
    for fitted in (GNG2D(10, n_iter=500, random_state=0).fit(points, None),
                   GNG2D(10, n_iter=500, random_state=0).fit(points, y=None)):
        np.testing.assert_array_equal(fitted.nodes_, plain)


def test_weights_passed_positionally_as_y_are_refused_with_the_keyword_to_use(points):
    gng = GNG2D(5)
    with pytest.raises(ParameterError, match=r"y must be None \(it is unused\), got an array of shape \(400,\); "
                                             r"pass point weights by name, fit\(X, sample_weight=w\)"):
        gng.fit(points, np.ones(len(points)))
    assert not hasattr(gng, "nodes_")


@pytest.mark.parametrize("name", FITTED)
def test_learned_attributes_before_fit_raise_not_fitted_error(name):
    gng = GNG2D(5)
    with pytest.raises(NotFittedError, match=f"not fitted yet, so it has no {name}: call fit") as caught:
        getattr(gng, name)
    assert isinstance(caught.value, AttributeError) and isinstance(caught.value, UrbanGNGError)
    assert not hasattr(gng, name)


def test_not_fitted_error_is_one_of_the_package_errors():
    assert "NotFittedError" in urbangng.__all__ and urbangng.NotFittedError is NotFittedError
    assert issubclass(NotFittedError, UrbanGNGError) and issubclass(NotFittedError, AttributeError)


def test_check_gng_parameters_takes_every_init_parameter_declared_once():
    from urbangng.gng.parameters import GNG_CONSTRAINTS

    # Each parameter but the node count is declared once, as data; the check reads GNG2D's own signature.
    assert sorted(GNG_CONSTRAINTS) == sorted(set(INIT_PARAMETERS) - {"n_nodes"})
    assert GNG2D._parameter_constraints is GNG_CONSTRAINTS
    defaults = {name: p.default for name, p in inspect.signature(GNG2D).parameters.items() if name != "n_nodes"}
    check_gng_parameters(10, **defaults)
    with pytest.raises(TypeError):
        check_gng_parameters(10, eps_winer=0.1)  # a typo is no GNG2D parameter
    with pytest.raises(ParameterError, match="n_points must be an integer >= 3"):
        check_gng_parameters(2, count_name="n_points")


def test_every_parameter_doc_opens_with_its_range_and_default():
    # The command line shows the first sentence of each description as the option's help.
    from urbangng.analyses.parameters import _docstring_help, first_sentence

    docs = _docstring_help(GNG2D.__doc__)
    assert sorted(docs) == sorted(INIT_PARAMETERS)
    for name in INIT_PARAMETERS:
        assert "default" in first_sentence(docs[name]), name


def test_every_learned_attribute_exists_after_fit(points):
    gng = GNG2D(10, n_iter=500, random_state=0).fit(points)
    assert all(hasattr(gng, name) for name in FITTED)


def test_an_unknown_attribute_is_a_plain_attribute_error():
    with pytest.raises(AttributeError, match="'GNG2D' object has no attribute 'node_'") as caught:
        _ = GNG2D(5).node_
    assert not isinstance(caught.value, NotFittedError)


def test_check_is_fitted_reads_the_estimator_before_and_after_fit(points):
    validation = pytest.importorskip("sklearn.utils.validation")
    exceptions = pytest.importorskip("sklearn.exceptions")
    gng = GNG2D(10, n_iter=500, random_state=0)
    with pytest.raises(exceptions.NotFittedError):
        validation.check_is_fitted(gng)
    gng.fit(points)
    validation.check_is_fitted(gng)
    validation.check_is_fitted(gng, "nodes_")


def test_pickling_keeps_the_fit_and_the_unfitted_state(points):
    unfitted = pickle.loads(pickle.dumps(GNG2D(**PLAIN)))
    assert unfitted.get_params() == PLAIN and not hasattr(unfitted, "nodes_")
    gng = GNG2D(10, n_iter=500, random_state=0).fit(points)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(gng)).nodes_, gng.nodes_)
