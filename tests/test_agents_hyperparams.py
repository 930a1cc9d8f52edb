"""Hyperparameter overrides and schedules: rl-zoo's ``lin_<x>`` for learning rate and clip range."""

import pytest
from stable_baselines3 import PPO

from agents.hyperparams import HyperparamError, parse_override, resolve, sb3_kwargs, validate


def test_linear_learning_rate_decays_from_start_to_zero():
    hp = resolve("scenario1", "mmdp", "quick", ["learning_rate:lin_1e-3", "clip_range:lin_0.3"])
    validate(hp)
    kw = sb3_kwargs(hp, PPO, 128)
    lr, clip = kw["learning_rate"], kw["clip_range"]
    assert lr(1.0) == pytest.approx(1e-3) and lr(0.25) == pytest.approx(2.5e-4) and lr(0.0) == 0.0
    assert clip(0.5) == pytest.approx(0.15)


@pytest.mark.parametrize("value", ["lin_x", "lin_-1", "cosine_1e-3"])
def test_bad_schedules_are_refused_with_the_value(value):
    hp = resolve("scenario1", "mmdp", "quick", [f"learning_rate:{value}"])
    with pytest.raises(HyperparamError, match=f"learning_rate = '{value}' is invalid"):
        validate(hp)


@pytest.mark.parametrize(
    ("item", "value"), [("learning_rate:3e-5", 3e-5), ("ent_coef:1E-2", 0.01), ("x:-2.5e+3", -2500.0)]
)
def test_a_number_in_exponent_form_is_a_number(item, value):
    key, got = parse_override(item)
    assert key == item.split(":")[0] and isinstance(got, float) and got == pytest.approx(value)


def test_an_exponent_rate_is_valid_at_the_top_and_inside_a_mapping():
    hp = resolve("scenario1", "mmdp", "quick", ["learning_rate:3e-5"])
    validate(hp)  # refused as the string '3e-5' before
    assert hp["learning_rate"] == pytest.approx(3e-5)
    _, nested = parse_override("warm_start:{learning_rate: 1e-3, epochs: [2, 5e0]}")
    assert nested == {"learning_rate": pytest.approx(1e-3), "epochs": [2, pytest.approx(5.0)]}


def test_a_string_that_only_looks_like_a_number_stays_a_string():
    assert parse_override("policy:e5") == ("policy", "e5")
    assert parse_override("learning_rate:lin_1e-3") == ("learning_rate", "lin_1e-3")
