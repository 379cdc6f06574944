"""Each trust model's update pinned to values worked out by hand on a few outcomes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import beta as beta_dist

from domain.errors import Invalid
from domain.params import InvalidParams
from domain.trust import MODELS, UnknownModel, make_model, model_params, parse_spec
from domain.trust.base import Trust, argmax, beta_trust, wilson_trust
from domain.trust.bayes_net import BayesNet, BayesNetParams, Network, trust_factor
from domain.trust.beta import Beta, BetaParams
from domain.trust.cumulative import Cumulative, CumulativeParams
from domain.trust.latent import Latent, LatentParams
from domain.trust.thompson import Thompson, ThompsonParams


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def close(trust: Trust, mean: float, low: float, high: float) -> None:
    assert (trust.mean, trust.low, trust.high) == pytest.approx((mean, low, high), abs=1e-9)


def test_the_registry_names_five_models_each_with_its_declared_parameters():
    assert list(MODELS) == ["cumulative", "beta", "thompson", "bayes-net", "latent"]
    for name, cls in MODELS.items():
        model = make_model(name, 3)
        assert model.name == name and isinstance(model.params, cls.Params) and model.reference and model.summary
        assert [t.mean for t in model.trust()] == [0.5, 0.5, 0.5]  # nothing known: even odds


def test_bad_models_and_parameters_are_refused_naming_the_problem():
    with pytest.raises(UnknownModel, match="unknown trust model 'trust-me'; the models are: cumulative, beta"):
        make_model("trust-me", 3)
    with pytest.raises(InvalidParams, match=r"forgetting must be in \(0, 1\], got 2"):
        model_params("beta", {"forgetting": 2})
    with pytest.raises(Invalid, match="'thompson' takes no parameter 'forgetting' \\(it takes: discount\\)"):
        model_params("thompson", {"forgetting": 0.5})
    assert parse_spec("beta:forgetting=0.9:explore=0") == ("beta", {"forgetting": 0.9, "explore": 0.0})
    assert parse_spec("bayes-net:episodic=true") == ("bayes-net", {"episodic": True})
    with pytest.raises(Invalid, match="rounds must be in 1..10000, got 0|rounds must be an integer in 1..10000"):
        parse_spec("cumulative:rounds=0")
    with pytest.raises(Invalid, match="episodic must be true or false, got 'maybe'"):
        parse_spec("bayes-net:episodic=maybe")
    with pytest.raises(Invalid, match="give key=value pairs"):
        parse_spec("latent:speed=3")


def test_intervals():
    # Wilson's score interval, 1 of 2: centre 0.5, half-width z sqrt(1/8 + z^2/16) / (1 + z^2/2)
    z = 1.959963984540054
    half = z * math.sqrt(0.125 + z * z / 16) / (1 + z * z / 2)
    close(wilson_trust(1, 2), 0.5, 0.5 - half, 0.5 + half)
    close(wilson_trust(0, 0), 0.5, 0.0, 1.0)
    close(beta_trust(3, 2), 0.6, beta_dist.ppf(0.025, 3, 2), beta_dist.ppf(0.975, 3, 2))
    assert argmax([0.2, 0.7, 0.1], rng()) == 1
    assert {argmax([0.5, 0.5, 0.1], rng(s)) for s in range(20)} == {0, 1}  # a tie, broken by the draw


def test_cumulative_asks_each_in_turn_then_trusts_the_best_mean_reward_for_good():
    model = Cumulative(3, CumulativeParams(rounds=2))
    outcomes = {0: [True, False], 1: [True, True], 2: [False, False]}
    asked = []
    for _ in range(6):
        i = model.choose(rng(), 0)
        asked.append(i)
        model.observe(i, outcomes[i][asked.count(i) - 1])
    assert asked == [0, 1, 2, 0, 1, 2]  # the study's sessions with each, in turn
    z = 1.959963984540054
    half = z * math.sqrt(0.125 + z * z / 16) / (1 + z * z / 2)
    close(model.trust()[0], 0.5, 0.5 - half, 0.5 + half)
    assert model.trust()[1].mean == 1.0 and model.trust()[2].mean == 0.0
    assert model.choose(rng(), 0) == 1 and model.decided == 1  # mean rewards 0, +1, -1
    for _ in range(5):  # decided once: what follows changes the trust, not the choice
        model.observe(1, False)
    assert model.trust()[1].mean == pytest.approx(2 / 7) and model.choose(rng(), 0) == 1 and model.trusted() == 1


def test_beta_reputation_forgets_by_lambda_at_each_outcome_of_the_same_instructor():
    model = Beta(2, BetaParams(forgetting=0.5, explore=0.0))
    model.observe(0, True)  # r = 1, s = 0
    assert model.reputation()[0] == pytest.approx(2 / 3)
    model.observe(0, False)  # r = 0.5, s = 1
    assert model.reputation()[0] == pytest.approx(1.5 / 3.5)
    model.observe(1, True)  # the other's outcome fades nothing of instructor 0
    model.observe(0, True)  # r = 1.25, s = 0.5
    assert (model.r[0], model.s[0]) == pytest.approx((1.25, 0.5))
    close(model.trust()[0], 2.25 / 3.75, beta_dist.ppf(0.025, 2.25, 1.5), beta_dist.ppf(0.975, 2.25, 1.5))
    assert model.trust()[1].mean == pytest.approx(2 / 3)
    assert model.choose(rng(), 0) == 1  # 2/3 > 0.6
    explorer = Beta(3, BetaParams(explore=1.0))
    assert {explorer.choose(rng(s), 0) for s in range(30)} == {0, 1, 2}


def test_thompson_discounts_every_instructor_at_each_outcome_and_asks_the_highest_draw():
    model = Thompson(3, ThompsonParams(discount=0.5))
    model.observe(0, True)  # S = (1, 0, 0), F = 0
    assert [t.mean for t in model.trust()] == pytest.approx([2 / 3, 0.5, 0.5])
    model.observe(1, False)  # S = (0.5, 0, 0), F = (0, 1, 0)
    assert list(model.s) == [0.5, 0, 0] and list(model.f) == [0, 1, 0]
    assert [t.mean for t in model.trust()] == pytest.approx([0.6, 1 / 3, 0.5])
    close(model.trust()[0], 0.6, beta_dist.ppf(0.025, 1.5, 1), beta_dist.ppf(0.975, 1.5, 1))
    for seed in range(10):  # the draws are the step generator's, one Beta draw per instructor
        draws = rng(seed).beta([1.5, 1, 1], [1, 2, 1])
        assert model.choose(rng(seed), 0) == int(np.argmax(draws))


def test_bayes_net_counts_each_advice_and_its_mirror_in_its_tables():
    model = BayesNet(2, BayesNetParams(explore=0.0))
    for helpful in (True, False, True):
        model.observe(0, helpful)
    net = model.networks[0]
    # helped: truth_a [X_R, Y_R, X_I, Y_I] = 1111 and its mirror 0000; misled: lie_a 0001 and lie_b 1110
    assert net.yi.tolist() == [[3, 2], [2, 3]]  # [X_I][Y_I], counts from 1
    assert net.xi.tolist() == [4, 4] and net.xr.tolist() == [4, 4]
    assert net.yr.tolist() == [[3, 1], [1, 2], [2, 1], [1, 3]]  # [2 Y_I + X_R][Y_R]
    close(model.trust()[0], 0.6, beta_dist.ppf(0.025, 3, 2), beta_dist.ppf(0.975, 3, 2))
    assert trust_factor(0.6) == pytest.approx(0.4) and trust_factor(0.9) == 1.0 and trust_factor(0.2) == -1.0
    assert model.trust_factors() == pytest.approx([0.4, 0.0])
    assert model.choose(rng(), 0) == 0


def test_the_episodic_memory_copies_episodes_by_surprise_and_gives_a_new_instructor_its_prior():
    net = Network()
    for t, label in enumerate(("truth_a", "lie_a", "truth_a")):
        net.add(label, t)
    # counts truth 3, 3, lies 2, 2 of 10: entropy 1.971; surprise of a truth log2(10/3) = 1.737, of a lie 2.322
    entropy = -(0.6 * math.log2(0.3) + 0.4 * math.log2(0.2))
    assert net.entropy() == pytest.approx(entropy) and net.surprise("lie_b") == pytest.approx(math.log2(5))
    # |1.737 - 1.971| rounds to 0.2, halved 0.1; |2.322 - 1.971| to 0.4, halved 0.2; faded by (3 - t + 1) / 2
    assert [net.copies(label, t, 3) for label, t in net.episodes] == [1, 1, 1, 1, 1, 1]  # 0.05, 0.13, 0.1
    assert net.copies("truth_a", 0, 30) == 0  # an old, unsurprising episode is forgotten
    model = BayesNet(2, BayesNetParams(episodic=True, generated=4, explore=0.0))
    for helpful in (True, False, True):
        model.observe(0, helpful)
    assert len(model.memory(3)) == 6
    assert model.choose(rng(3), 0) == 0 and len(model.networks[1].episodes) == 0  # 0.6 > 0.5: 1 is not asked ...
    model.observe(0, False)
    model.observe(0, False)  # 3 / 7 < 0.5 ...
    assert len(model.memory(5)) >= 4
    assert model.choose(rng(3), 0) == 1  # ... so 1 is asked, and gets its prior
    assert len(model.networks[1].episodes) == 8  # 4 drawn, each with its mirror
    assert model.networks[1].yi.sum() == 4 + 8
    plain = BayesNet(2, BayesNetParams(episodic=False, explore=0.0))
    plain.observe(0, False)
    assert plain.choose(rng(), 0) == 1 and plain.networks[1].episodes == []


def test_latent_trust_is_a_kalman_step_on_a_logistic_observation():
    model = Latent(2, LatentParams(sigma=1.0, process_noise=0.0, prior_variance=1.0, optimism=0.0))
    model.observe(0, True)  # p = 0.5, h = 0.25: v = 1 / 1.25 = 0.8, m = 0.8 * 0.5 = 0.4
    assert (model.m[0], model.v[0]) == pytest.approx((0.4, 0.8))
    sig = 1 / (1 + math.exp(-0.4))
    close(model.trust()[0], sig, 1 / (1 + math.exp(-(0.4 - 1.959963984540054 * math.sqrt(0.8)))),
          1 / (1 + math.exp(-(0.4 + 1.959963984540054 * math.sqrt(0.8)))))
    model.observe(0, False)  # p = 0.598688, h = 0.240261: v = 0.671023, m = 0.4 - 0.671023 * 0.598688
    assert (model.m[0], model.v[0]) == pytest.approx((-0.0017331, 0.6710232), abs=1e-6)
    noisy = Latent(2, LatentParams(process_noise=0.1))
    noisy.observe(0, True)  # the walk first: v = 1.1 for both; then 1 / (1 / 1.1 + 0.25)
    assert noisy.v.tolist() == pytest.approx([1 / (1 / 1.1 + 0.25), 1.1])
    assert noisy.choose(rng(), 0) == 0  # m + sqrt(v): 0.4545... + 0.93 > 0 + 1.05
    cautious = Latent(2, LatentParams(process_noise=0.1, optimism=10.0))
    cautious.observe(0, True)
    assert cautious.choose(rng(), 0) == 1  # very optimistic: the less known one


def test_every_model_is_replayable_from_its_outcomes_and_draws():
    outcomes = np.random.default_rng(5).random(200) < 0.6
    for name in MODELS:
        runs = []
        for _ in range(2):
            model, choices = make_model(name, 3, {"episodic": True} if name == "bayes-net" else None), []
            for k, helpful in enumerate(outcomes):
                choices.append(model.choose(np.random.default_rng([7, k]), k))
                model.observe(choices[-1], bool(helpful))
            runs.append((choices, [t.as_dict() for t in model.trust()]))
        assert runs[0] == runs[1], name
        assert len(set(runs[0][0])) >= 2, name  # each model asks more than one instructor


def test_the_docs_model_is_one_file_and_one_registry_entry(monkeypatch):
    """docs/trust-models.md's 'Adding a model': its file, as the page shows it, and its entry."""
    import re
    from pathlib import Path

    import domain.trust as trust

    page = (Path(__file__).resolve().parents[2] / "docs" / "trust-models.md").read_text()
    source = re.search(r"```python\n(# domain/trust/greedy.py.*?)```", page, re.S).group(1)
    import sys
    import types

    module = types.ModuleType("domain.trust.greedy")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    exec(compile(source, "domain/trust/greedy.py", "exec"), module.__dict__)
    monkeypatch.setitem(trust.MODELS, "greedy", module.Greedy)
    model = make_model("greedy", 3, parse_spec("greedy:explore=0")[1])
    model.observe(2, True)
    assert model.choose(rng(), 1) == 2 and model.trusted() == 2
