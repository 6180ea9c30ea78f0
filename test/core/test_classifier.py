from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tirefriction_ros.core.classifier import (
    SurfaceClassifier,
    best_threshold,
    calibrate_classifier,
)
from tirefriction_ros.core.errors import EstimationError
from tirefriction_ros.core.params import ClassifierParams

PARAMS = ClassifierParams(mu_cut=0.4, surfaces=('lubricated', 'dry'), mu_max=(0.6, 1.0),
                          k_mean=(22.0, 32.0), k_std=(3.0, 3.0), k_threshold=(27.0,))


def test_threshold_picks_the_class_and_its_mu_max() -> None:
    c = SurfaceClassifier(PARAMS)
    low, high, edge = c.classify(20.0, 0.45), c.classify(35.0, 0.41), c.classify(27.0, 0.5)
    assert (low.surface, low.mu_max) == ('lubricated', 0.6)
    assert (high.surface, high.mu_max) == ('dry', 1.0)
    assert edge.surface == 'dry'  # k equal to the threshold counts as above


def test_confidence_is_the_gaussian_posterior() -> None:
    c = SurfaceClassifier(PARAMS)
    # equal stds: log-odds = ((k-22)^2 - (k-32)^2) / (2*9); at k=30: (64-4)/18
    expected = 1.0 / (1.0 + np.exp(-(64.0 - 4.0) / 18.0))
    np.testing.assert_allclose(c.classify(30.0, 0.5).confidence, expected, rtol=1e-12)
    np.testing.assert_allclose(c.classify(27.0, 0.5).confidence, 0.5, rtol=1e-12)
    np.testing.assert_allclose(c.posterior(1e6).sum(), 1.0, rtol=1e-12)


def test_undecided_when_demand_is_short_or_slope_invalid() -> None:
    c = SurfaceClassifier(PARAMS)
    short = c.classify(30.0, 0.39)
    assert not short.decided and short.reason == 'demand below mu_cut' and short.mu_max is None
    assert c.classify(float('nan'), 0.5).reason == 'no valid slope'
    assert c.classify(-3.0, 0.5).reason == 'no valid slope'
    assert c.classify(30.0, 0.5).confidence > 0


def test_three_classes() -> None:
    params = ClassifierParams(surfaces=('ice', 'wet', 'dry'), mu_max=(0.2, 0.6, 1.0),
                              k_mean=(10.0, 22.0, 32.0), k_std=(2.0, 3.0, 3.0),
                              k_threshold=(15.0, 27.0))
    c = SurfaceClassifier(params)
    assert [c.classify(k, 0.5).surface for k in (5.0, 20.0, 40.0)] == ['ice', 'wet', 'dry']


def test_best_threshold_by_hand() -> None:
    fit = best_threshold([18.0, 20.0, 27.0], [25.0, 30.0, 33.0])
    assert (fit.errors, fit.threshold, fit.n) == (1, 22.5, 6)
    perfect = best_threshold([10.0, 11.0], [20.0, 21.0])
    assert perfect.errors == 0 and perfect.threshold == 15.5
    assert best_threshold([10.0, np.nan], [20.0]).errors == 1  # no slope is an error


def test_best_threshold_needs_both_groups() -> None:
    with pytest.raises(ValueError, match='both groups'):
        best_threshold([], [1.0])


def test_calibration_recovers_class_statistics_and_separates_them() -> None:
    rng = np.random.default_rng(42)
    k = np.concatenate([rng.normal(22.0, 2.0, 40), rng.normal(32.0, 2.0, 60)])
    truth = np.concatenate([rng.uniform(0.45, 0.75, 40), rng.uniform(0.85, 1.15, 60)])
    fitted = calibrate_classifier(k, truth, PARAMS)
    np.testing.assert_allclose(fitted.k_mean, [22.0, 32.0], atol=1.0)
    np.testing.assert_allclose(fitted.k_std, [2.0, 2.0], atol=0.6)
    np.testing.assert_allclose(fitted.mu_max, [0.6, 1.0], atol=0.05)
    assert 24.0 < fitted.k_threshold[0] < 30.0
    decisions = [SurfaceClassifier(fitted).classify(x, 0.5).surface for x in k]
    right = sum(d == ('lubricated' if t < 0.8 else 'dry') for d, t in zip(decisions, truth,
                                                                         strict=True))
    assert right >= 95


def test_calibration_needs_events_of_every_class() -> None:
    with pytest.raises(EstimationError, match="surface 'lubricated'"):
        calibrate_classifier([30.0, 31.0, 32.0], [1.0, 0.9, 1.1], PARAMS)


def test_calibration_refuses_slopes_that_fall_with_mu_max() -> None:
    with pytest.raises(EstimationError, match='do not rise'):
        calibrate_classifier([40.0, 41.0, 20.0, 21.0], [0.6, 0.6, 1.0, 1.0], PARAMS)


def test_likelihood_classifier_abstains_near_the_boundary_and_widens_with_k_std() -> None:
    from tirefriction_ros.core.classifier import LikelihoodClassifier, make_classifier
    from tirefriction_ros.core.params import ClassifierParams

    params = ClassifierParams(method='likelihood', k_mean=(22.0, 32.0), k_std=(3.0, 3.0),
                              k_noise_std=1.0, min_probability=0.8)
    c = make_classifier(params)
    assert isinstance(c, LikelihoodClassifier)
    p = c.posterior(27.0)
    np.testing.assert_allclose(p, [0.5, 0.5], rtol=1e-12, err_msg='equal classes, midpoint')
    assert c.classify(27.0, 0.5).surface is None
    assert c.classify(27.0, 0.5).reason.startswith('unsure')
    sure = c.classify(35.0, 0.5)
    assert sure.surface == 'dry' and sure.confidence > 0.95
    # a poor fit of the same slope is less sure
    assert c.posterior(31.0, k_std=8.0)[1] < c.posterior(31.0, k_std=1.0)[1]
    # a fit no poorer than the calibration's changes nothing
    np.testing.assert_allclose(c.posterior(31.0, k_std=0.5), c.posterior(31.0), rtol=1e-12)
    assert c.classify(35.0, 0.2).reason == 'demand below mu_cut'


def test_calibration_keeps_the_method_and_learns_the_typical_k_std() -> None:
    from tirefriction_ros.core.classifier import calibrate_classifier
    from tirefriction_ros.core.params import ClassifierParams

    template = ClassifierParams(method='likelihood', min_probability=0.9)
    k = [20.0, 21.0, 23.0, 30.0, 33.0, 35.0]
    truth = [0.5, 0.6, 0.55, 1.0, 0.9, 1.1]
    fitted = calibrate_classifier(k, truth, template, k_std=[1.0, 1.0, 1.0, 2.0, 2.0, 2.0])
    assert fitted.method == 'likelihood' and fitted.min_probability == 0.9
    np.testing.assert_allclose(fitted.k_noise_std, math.sqrt(2.5), rtol=1e-12)


def test_unknown_method_is_a_config_error() -> None:
    from tirefriction_ros.core.errors import ConfigError
    from tirefriction_ros.core.params import ClassifierParams

    with pytest.raises(ConfigError, match=r'classifier\.method'):
        ClassifierParams(method='neural')


def test_unlabelled_calibration_is_within_1_5x_of_the_labelled_one() -> None:
    from tirefriction_ros.core.classifier import calibrate_unlabelled

    rng = np.random.default_rng(77)
    template = ClassifierParams()

    def draw(n_low: int, n_high: int) -> tuple[np.ndarray, np.ndarray]:
        k = np.concatenate([rng.normal(22.0, 2.9, n_low), rng.normal(32.0, 4.5, n_high)])
        truth = np.concatenate([np.full(n_low, 0.6), np.full(n_high, 1.0)])
        return k, truth

    k_train, truth_train = draw(30, 50)
    k_test, truth_test = draw(300, 500)
    labelled = calibrate_classifier(k_train, truth_train, template)
    unlabelled = calibrate_unlabelled(k_train, template)

    def error(params: ClassifierParams) -> float:
        high = k_test > params.k_threshold[0]
        return float(np.mean(high != (truth_test > 0.8)))

    assert error(unlabelled) <= 1.5 * error(labelled), (error(unlabelled), error(labelled))
    np.testing.assert_allclose(unlabelled.k_mean, [22.0, 32.0], rtol=0.1)
    # a stiff tyre: every slope doubled; the fixed default threshold calls everything dry
    stiff = calibrate_unlabelled(2.0 * k_train, template)
    assert error(dataclasses.replace(stiff, k_threshold=(stiff.k_threshold[0] / 2,))) <= (
        1.5 * error(labelled))
    assert float(np.mean((2.0 * k_test > template.k_threshold[0]) != (truth_test > 0.8))) > 0.3


def test_unlabelled_calibration_keeps_a_few_stiff_brakings_in_the_stiffer_class() -> None:
    from tirefriction_ros.core.classifier import calibrate_unlabelled

    # 16 slopes of four all-wheel brakings, two far above the rest: in a Gaussian mixture
    # with free variances those two alone became a class, and the other shrank to nothing
    k = np.array([23.87, 24.28, 25.14, 26.34, 29.9, 30.25, 33.21, 34.67, 35.56, 35.84,
                  36.13, 36.78, 38.59, 39.87, 51.46, 52.76])
    params = calibrate_unlabelled(k, ClassifierParams())
    low, high = params.k_mean
    assert low < 28.0 < high < 45.0, params.k_mean
    threshold = params.k_threshold[0]
    assert np.sum(k > threshold) >= 10, 'the stiff ones are not a class of two'
    assert np.all(k[-2:] > threshold)


def test_unlabelled_calibration_needs_enough_slopes() -> None:
    from tirefriction_ros.core.classifier import calibrate_unlabelled

    with pytest.raises(EstimationError, match='at least 8'):
        calibrate_unlabelled([20.0, 30.0, math.nan], ClassifierParams())


def _shape_events(rng: np.random.Generator, n_low: int, n_high: int) -> tuple[list, np.ndarray]:
    """Fits of a soft-to-stiff tyre family: the slope overlaps, the curvature does not."""
    from tirefriction_ros.core.regression import CurvatureFit

    compliance = rng.uniform(1 / 40, 1 / 24, n_low + n_high)
    mu_max = np.concatenate([np.full(n_low, 0.6), np.full(n_high, 1.0)])
    curvature = compliance / (3 * mu_max) + rng.normal(0.0, 0.0012, compliance.size)
    noise = (1e-7, 0.0, 1e-7)
    return [CurvatureFit(a, b, noise, 80) for a, b in zip(compliance, curvature,
                                                         strict=True)], mu_max


def test_shape_classifier_separates_classes_the_slope_alone_mixes() -> None:
    from tirefriction_ros.core.classifier import ShapeClassifier, calibrate_shape

    rng = np.random.default_rng(11)
    train, truth = _shape_events(rng, 20, 30)
    test, test_truth = _shape_events(rng, 200, 300)
    template = ClassifierParams(mu_cut=0.4, min_probability=0.75)
    k_train = [1.0 / f.compliance for f in train]
    labelled = calibrate_shape(train, (truth > 0.8).astype(int), template, k_train,
                               np.full(len(train), 0.1))
    # the curvature helps here, so the calibration keeps it
    means = np.asarray(labelled.shape_mean).reshape(-1, 2)
    assert means[0, 1] > means[1, 1]
    c = ShapeClassifier(labelled)
    decisions = [c.classify(1.0 / f.compliance, 0.5, 0.1, shape=f).surface for f in test]
    decided = [(d, t) for d, t in zip(decisions, test_truth, strict=True) if d is not None]
    wrong = sum(d != ('lubricated' if t < 0.8 else 'dry') for d, t in decided)
    assert len(decided) >= 0.8 * len(test) and wrong <= 0.05 * len(decided), (
        len(decided), wrong)
    # the paper's threshold on the slope (1/a here) cannot: both classes share the stiffness
    k = np.array([1.0 / f.compliance for f in test])
    best = min(np.mean((k > t) != (test_truth > 0.8)) for t in np.linspace(20, 45, 251))
    assert best > 0.3
    # a braking below mu_cut is undecided; one without a curvature fit falls back to k
    assert c.classify(30.0, 0.2, shape=test[0]).reason == 'demand below mu_cut'
    assert c.classify(35.0, 0.5).surface == 'dry'


def _slope_events(rng: np.random.Generator, n_low: int, n_high: int,
                  noisy_curvature: bool = True) -> tuple[list, np.ndarray, np.ndarray]:
    """Fits whose slope separates the classes (log-normal, a heavy tail of stiff dry
    brakings) and whose curvature is noise: what ABS wheel speeds give today."""
    from tirefriction_ros.core.regression import CurvatureFit

    k = np.concatenate([22.0 * np.exp(rng.normal(0.0, 0.12, n_low)),
                        32.0 * np.exp(rng.standard_t(4, n_high) * 0.12)])
    b = rng.normal(0.02, 0.025 if noisy_curvature else 1e-4, k.size)
    fits = [CurvatureFit(1.0 / v, w, (1e-6, 0.0, 6e-4), 80) for v, w in zip(k, b, strict=True)]
    return fits, k, np.concatenate([np.zeros(n_low, int), np.ones(n_high, int)])


def test_shape_never_does_much_worse_than_the_paper_rule_when_the_curvature_is_noise() -> None:
    from tirefriction_ros.core.classifier import ShapeClassifier, calibrate_shape

    rng = np.random.default_rng(5)
    template = ClassifierParams(trust_curvature=False)
    test, k_test, y_test = _slope_events(rng, 400, 600)
    for _ in range(5):
        train, k, y = _slope_events(rng, 10, 18)
        params = calibrate_shape(train, y, template, k, np.full(k.size, 1.0))
        # 16-28 brakings: the noise curvature is left out, the slope decides
        means = np.asarray(params.shape_mean).reshape(-1, 2)
        c = ShapeClassifier(params)
        posts = np.array([c.posterior(v, 1.0, f) for v, f in zip(k_test, test, strict=True)])
        decided = posts.max(axis=1) >= params.min_probability
        shape_error = np.mean(np.argmax(posts[decided], axis=1) != y_test[decided])
        threshold = best_threshold(k[y == 0], k[y == 1]).threshold
        paper_error = np.mean((k_test > threshold) != y_test)
        assert shape_error <= paper_error + 0.02, (shape_error, paper_error, means)
        assert 1.0 - decided.mean() <= 0.15


def test_the_curvature_test_can_be_turned_off_to_keep_the_curvature() -> None:
    from tirefriction_ros.core.classifier import calibrate_shape

    rng = np.random.default_rng(5)
    train, k, y = _slope_events(rng, 10, 18)
    # the curvature is noise: the left-out events score better without it, so it cancels
    tested = calibrate_shape(train, y, ClassifierParams(trust_curvature=False), k,
                             np.full(k.size, 1.0))
    low, high = np.asarray(tested.shape_mean).reshape(-1, 2)[:, 1]
    assert low == high
    kept = calibrate_shape(train, y, ClassifierParams(), k, np.full(k.size, 1.0))
    b = np.array([f.curvature for f in train])
    means = np.asarray(kept.shape_mean).reshape(-1, 2)[:, 1]
    # kept, each class has its own (robust) mean curvature, near its plain mean
    assert means[0] != means[1]
    for c in (0, 1):
        assert abs(means[c] - b[y == c].mean()) < 0.5 * b[y == c].std(), (means, c)
    assert tested.shape_cov[1] == 0.0
    # the slope's statistics do not depend on the test
    assert kept.shape_mean[0::2] == tested.shape_mean[0::2]


def test_shrinkage_keeps_a_covariance_of_few_events_well_conditioned() -> None:
    from tirefriction_ros.core.classifier import shrink_covariance, shrinkage_intensity

    rng = np.random.default_rng(3)
    # 16 independent events: the sample correlation is chance, so it is shrunk hard
    few = rng.normal(size=(16, 2)) * [0.1, 0.02]
    weight = shrinkage_intensity(few)
    assert weight > 0.3
    nearly_singular = np.array([[1.0, 0.9999], [0.9999, 1.0]])
    assert np.linalg.cond(nearly_singular) > 1e4
    assert np.linalg.cond(shrink_covariance(nearly_singular, weight)) < 10.0
    # 500 strongly correlated events: the correlation is real, and it is kept
    x = rng.normal(size=500)
    many = np.column_stack([x, x + 0.1 * rng.normal(size=500)])
    assert shrinkage_intensity(many) < 0.01
    with pytest.raises(ValueError, match='weight'):
        shrink_covariance(nearly_singular, 1.5)


def test_unlabelled_shape_calibration_recovers_the_classes_despite_a_heavy_tail() -> None:
    from tirefriction_ros.core.classifier import (
        ShapeClassifier,
        calibrate_shape,
        calibrate_shape_unlabelled,
    )

    rng = np.random.default_rng(8)
    template = ClassifierParams()
    test, k_test, y_test = _slope_events(rng, 400, 600)
    ratios = []
    for _ in range(5):
        train, k, y = _slope_events(rng, 10, 18)
        # the vehicle is stiffer than the template's: only the classes' gap is a prior
        k = 2.0 * k
        train = [dataclasses.replace(f, compliance=f.compliance / 2.0) for f in train]
        unlabelled = calibrate_shape_unlabelled(train, template, k, np.full(k.size, 2.0))
        labelled = calibrate_shape(train, y, template, k, np.full(k.size, 2.0))
        means = np.exp(np.asarray(unlabelled.shape_mean).reshape(-1, 2)[:, 0])
        assert 36.0 < means[0] < 52.0 and 56.0 < means[1] < 76.0, means
        errors = []
        for params in (unlabelled, labelled):
            c = ShapeClassifier(params)
            d = [c.classify(2.0 * v, 0.5, 2.0, f) for v, f in zip(k_test, test, strict=True)]
            pairs = [(x.surface == 'dry', t) for x, t in zip(d, y_test, strict=True)
                     if x.decided]
            errors.append(np.mean([p != t for p, t in pairs]))
        ratios.append(errors[0] / max(errors[1], 1e-3))
    assert np.mean(ratios) <= 1.5, ratios


def _secant_events(rng: np.random.Generator, n_low: int,
                   n_high: int) -> tuple[list, np.ndarray, np.ndarray]:
    """Fits whose curvature follows the brush model's secant effect, b = beta rho_c / k,
    under noise, and whose slopes overlap more than `_slope_events`'s."""
    from tirefriction_ros.core.regression import CurvatureFit, secant_curvature

    rho = secant_curvature((0.6, 1.0), 0.4)
    k = np.concatenate([22.0 * np.exp(rng.normal(0.0, 0.2, n_low)),
                        32.0 * np.exp(rng.standard_t(4, n_high) * 0.2)])
    y = np.concatenate([np.zeros(n_low, int), np.ones(n_high, int)])
    b = 0.5 * rho[y] / k + rng.normal(0.0, 0.012, k.size)
    fits = [CurvatureFit(1.0 / v, w, (1e-6, 0.0, 1e-4), 80) for v, w in zip(k, b, strict=True)]
    return fits, k, y


def _error(params: ClassifierParams, fits: list, k: np.ndarray, y: np.ndarray) -> float:
    from tirefriction_ros.core.classifier import make_classifier

    c = make_classifier(params)
    d = [c.classify(v, 0.5, 1.0, f) for v, f in zip(k, fits, strict=True)]
    return float(np.mean([(x.surface == 'dry') != t for x, t in zip(d, y, strict=True)
                          if x.decided]))


def test_unlabelled_shape_calibration_learns_the_curvature_of_the_secant_effect() -> None:
    from tirefriction_ros.core.classifier import calibrate_shape_unlabelled

    rng = np.random.default_rng(11)
    template = ClassifierParams(trust_curvature=False)
    test, k_test, y_test = _secant_events(rng, 400, 600)
    unlabelled, slope_only = [], []
    for _ in range(5):
        train, k, y = _secant_events(rng, 10, 18)
        params = calibrate_shape_unlabelled(train, template, k, np.full(k.size, 1.0))
        # b k of each class: 0.5 rho = 0.68 and 0.25, in the brush model's ratio 2.68
        b = np.asarray(params.shape_mean).reshape(-1, 2)
        relative = b[:, 1] * np.exp(b[:, 0])
        assert 0.35 < relative[0] < 1.0 and 2.0 < relative[0] / relative[1] < 4.5, relative
        unlabelled.append(_error(params, test, k_test, y_test))
        labelled = calibrate_classifier(k, np.where(y == 1, 1.0, 0.6),
                                        dataclasses.replace(template, method='likelihood'))
        slope_only.append(_error(labelled, test, k_test, y_test))
    # without labels the curvature still beats the labelled slope alone
    assert np.mean(unlabelled) < 0.85 * np.mean(slope_only), (unlabelled, slope_only)


def test_a_curvature_that_is_noise_costs_the_unlabelled_classes_little() -> None:
    from tirefriction_ros.core.classifier import calibrate_shape_unlabelled, calibrate_unlabelled

    rng = np.random.default_rng(12)
    template = ClassifierParams(trust_curvature=False)
    test, k_test, y_test = _slope_events(rng, 400, 600)
    shape, slope, cancelled = [], [], 0
    for _ in range(8):
        train, k, _ = _slope_events(rng, 10, 18)
        params = calibrate_shape_unlabelled(train, template, k, np.full(k.size, 2.0))
        means = np.asarray(params.shape_mean).reshape(-1, 2)
        cancelled += int(means[0, 1] == means[1, 1])
        shape.append(_error(params, test, k_test, y_test))
        slopes = calibrate_unlabelled(k, dataclasses.replace(template, method='likelihood'))
        slope.append(_error(slopes, test, k_test, y_test))
    # the brush model explains such a curvature no better than one mean: mostly left out
    assert cancelled >= 5, cancelled
    assert np.mean(shape) <= 1.1 * np.mean(slope), (shape, slope)


def test_a_poor_fit_is_less_sure() -> None:
    import math

    from tirefriction_ros.core.classifier import ShapeClassifier
    from tirefriction_ros.core.regression import CurvatureFit

    params = ClassifierParams(shape_mean=(math.log(22.0), 0.03, math.log(32.0), 0.01),
                              shape_cov=(0.01, 0.0, 1e-4), shape_noise_cov=(1e-4, 0.0, 1e-5))
    c = ShapeClassifier(params)
    good = c.shape_posterior(29.0, 0.3, CurvatureFit(0.034, 0.012, (1e-6, 0.0, 1e-5), 80))
    poor_curve = c.shape_posterior(29.0, 0.3, CurvatureFit(0.034, 0.012, (1e-6, 0.0, 1e-2), 80))
    poor_slope = c.shape_posterior(29.0, 6.0, CurvatureFit(0.034, 0.012, (1e-6, 0.0, 1e-5), 80))
    assert 0.5 < poor_curve[1] < good[1]
    assert 0.5 < poor_slope[1] < good[1]
    # the priors weigh in: a dry prior of 0.9 is surer of dry
    dry = ShapeClassifier(dataclasses.replace(params, prior=(0.1, 0.9)))
    assert dry.shape_posterior(29.0, 0.3, CurvatureFit(0.034, 0.012, (1e-6, 0.0, 1e-5), 80))[
        1] > good[1]


def test_shape_statistics_must_be_a_covariance() -> None:
    from tirefriction_ros.core.errors import ConfigError

    with pytest.raises(ConfigError, match=r'classifier\.shape_cov'):
        ClassifierParams(shape_cov=(1e-5, 1e-3, 1e-5))
    with pytest.raises(ConfigError, match=r'classifier\.shape_mean'):
        ClassifierParams(shape_mean=(0.04, 0.02, 0.03))



def _spread_events(rng: np.random.Generator, n_low: int, n_high: int,
                   secant: bool = True) -> tuple[list, np.ndarray, np.ndarray]:
    """Fits like a stiff Magic-Formula tyre's with the slip matched and the rings corrected:
    the slopes overlap; the low-mu_max curvature is wide and falls with the slope, the
    dry one tight (``secant`` False swaps the classes' curvatures)."""
    from tirefriction_ros.core.regression import CurvatureFit

    y = np.concatenate([np.zeros(n_low, int), np.ones(n_high, int)])
    z = rng.normal(size=(y.size, 2))
    log_k = np.where(y == 0, 4.0 + 0.14 * z[:, 0], 4.15 + 0.12 * z[:, 0])
    wide = 0.016 + 0.006 * (-0.7 * z[:, 0] + 0.71 * z[:, 1])
    tight = 0.0036 + 0.0025 * z[:, 1]
    b = np.where(y == 0, wide, tight) if secant else np.where(y == 0, tight, wide)
    k = np.exp(log_k)
    fits = [CurvatureFit(1.0 / v, w, (1e-6, 0.0, 1e-6), 80) for v, w in zip(k, b, strict=True)]
    return fits, k, y


def test_a_trusted_curvature_finds_the_classes_that_the_slope_mixes() -> None:
    from tirefriction_ros.core.classifier import calibrate_shape, calibrate_shape_unlabelled

    rng = np.random.default_rng(5)
    test, k_test, y_test = _spread_events(rng, 360, 640)
    template = ClassifierParams(k_mean=(55.0, 72.0), trust_curvature=False)
    trusted = dataclasses.replace(template, trust_curvature=True)
    joint, slope, labelled = [], [], []
    for _ in range(5):
        train, k, y = _spread_events(rng, 40, 72)
        spread = np.full(k.size, 1.0)
        joint.append(_error(calibrate_shape_unlabelled(train, trusted, k, spread),
                            test, k_test, y_test))
        slope.append(_error(calibrate_shape_unlabelled(train, template, k, spread),
                            test, k_test, y_test))
        labelled.append(_error(calibrate_shape(train, y, trusted, k, spread),
                               test, k_test, y_test))
    # the classes of the slope alone misplace many events; with the curvature, few
    assert np.mean(joint) <= 1.5 * np.mean(labelled), (joint, labelled)
    assert np.mean(joint) <= 0.6 * np.mean(slope), (joint, slope)


def test_classes_without_the_secant_effect_are_the_slopes() -> None:
    from tirefriction_ros.core.classifier import unlabelled_classes

    rng = np.random.default_rng(6)
    template = ClassifierParams(k_mean=(55.0, 72.0), trust_curvature=True)
    train, k, _ = _spread_events(rng, 40, 72)
    assert unlabelled_classes(train, template, k).by_curvature
    # below the class cut the curvature is mostly noise: the slope decides there
    low = dataclasses.replace(template, mu_cut=0.3)
    assert not unlabelled_classes(train, low, k).by_curvature
    # a curvature that rises with the slope is not the secant effect: the slope decides
    swapped, k, _ = _spread_events(rng, 40, 72, secant=False)
    found = unlabelled_classes(swapped, template, k)
    assert not found.by_curvature
    slope = unlabelled_classes(swapped, dataclasses.replace(template, trust_curvature=False), k)
    np.testing.assert_array_equal(found.responsibility, slope.responsibility)


def test_the_shape_statistics_take_classes_found_elsewhere() -> None:
    from tirefriction_ros.core.classifier import (
        UnlabelledClasses,
        calibrate_shape,
        calibrate_shape_unlabelled,
    )

    rng = np.random.default_rng(7)
    template = ClassifierParams(k_mean=(55.0, 72.0), trust_curvature=True)
    train, k, y = _spread_events(rng, 40, 72)
    given = np.eye(2)[y]
    given[:4] = math.nan
    params = calibrate_shape_unlabelled(train, template, k, np.full(k.size, 1.0),
                                        classes=UnlabelledClasses(given, by_curvature=True))
    # the given classes are the truth: their means are the labelled calibration's
    keep = slice(4, None)
    labelled = calibrate_shape(train[keep], y[keep], template, k[keep], np.full(k.size - 4, 1.0))
    np.testing.assert_allclose(params.shape_mean, labelled.shape_mean, rtol=0.02, atol=5e-4)
    with pytest.raises(ValueError, match='one row of 2 per event'):
        calibrate_shape_unlabelled(train, template, k,
                                   classes=UnlabelledClasses(given[1:], by_curvature=True))
    few = np.full(given.shape, math.nan)
    few[4:10] = given[4:10]
    with pytest.raises(EstimationError, match='with a class, got 6'):
        calibrate_shape_unlabelled(train, template, k,
                                   classes=UnlabelledClasses(few, by_curvature=True))
