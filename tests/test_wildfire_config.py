"""Game configuration: validation messages (field, value, what is allowed) and the shipped scenarios."""

from __future__ import annotations

import dataclasses

import pytest

from wildfire import ConfigError, GameConfig, Region, Wind, config_from_dict, load_scenario, scenario_names

SCENARIOS = [
    "agents4",
    "agents6",
    "agents8",
    "authors-train",
    "scenario1",
    "scenario1-w0.0",
    "scenario1-w0.2",
    "scenario1-w0.4",
    "scenario1-w0.6",
    "scenario1-w0.8",
    "scenario1-w1.0",
    "scenario2",
    "scenario3",
    "scenario4",
    "scenario5",
    "windy1",
]


def invalid(match: str, **changes) -> None:
    """``GameConfig(**changes)`` raises ConfigError whose message contains every ``|``-part of match."""
    with pytest.raises(ConfigError) as err:
        GameConfig(**changes)
    for part in match.split("|"):
        assert part in str(err.value), f"{part!r} not in {str(err.value)!r}"


# ---- validation: one test per rule of GameConfig ----------------------------------------------
def test_config_error_is_a_value_error():
    """Callers can catch ConfigError as ValueError."""
    assert issubclass(ConfigError, ValueError)


def test_even_fire_size_is_rejected():
    """The initial fire needs a center cell."""
    invalid("fire_size = 2|odd", fire_size=2)


def test_fire_larger_than_the_forest_is_rejected():
    """The fire square must fit inside the forest."""
    invalid("fire_size = 17|at most the forest size n = 15", fire_size=17)


@pytest.mark.parametrize("dim", ["width", "height"])
def test_even_region_size_is_rejected(dim):
    """Regions need a center cell."""
    w, h = (4, 3) if dim == "width" else (3, 4)
    regions = (Region((5, 5), w, h), Region((11, 12), 3, 3))
    invalid(f"regions[0].{dim} = 4|odd", regions=regions)


def test_region_outside_the_forest_is_rejected():
    """A region reaching past the edge names its extent."""
    regions = (Region((14, 5), 3, 3), Region((11, 12), 3, 3))
    invalid("regions[0]|x 13..15|inside the 15 x 15 forest", regions=regions)


def test_region_center_outside_the_forest_is_rejected():
    """A center off the grid is named with the allowed range."""
    regions = (Region((11, 5), 3, 3), Region((20, 12), 1, 1))
    invalid("regions[1].center = (20, 12)|0 <= x, y <= 14", regions=regions)


def test_agent_start_outside_the_forest_is_rejected():
    """Starts are forest cells."""
    invalid("agent_starts[1] = (11, 15)|inside the 15 x 15 forest", agent_starts=((11, 5), (11, 15)))


def test_two_agents_on_one_start_are_rejected():
    """Starts are distinct; the message names the shared cell."""
    invalid("agent_starts|two agents start on (3, 3)", agent_starts=((3, 3), (3, 3)))


def test_one_start_per_agent_is_required():
    """The number of starts matches the number of agents."""
    invalid("agent_starts|one start per agent (2 agents)", agent_starts=((3, 3),))


@pytest.mark.parametrize(
    ("name", "value"), [("alpha", 1.5), ("alpha", -0.1), ("beta", 2.0), ("delta_beta", -0.5)]
)
def test_probabilities_outside_unit_interval_are_rejected(name, value):
    """alpha, beta and delta_beta are probabilities."""
    invalid(f"{name} = {value}|a probability in [0, 1]", **{name: value})


def test_wind_rates_outside_unit_interval_are_rejected():
    """Each wind rate is a probability, named with its ``wind.`` prefix."""
    invalid("wind.alpha_up = 1.2|[0, 1]", wind=Wind(0.2, 0.15, 1.2))


def test_delta_beta_above_beta_is_rejected():
    """Eq. 15 needs delta_beta <= beta."""
    invalid("delta_beta = 0.8|at most beta = 0.5", beta=0.5, delta_beta=0.8)


@pytest.mark.parametrize("w", [-0.1, 1.1])
def test_altruism_weight_outside_unit_interval_is_rejected(w):
    """w is in [0, 1]."""
    invalid(f"altruism_weight = {w}|[0, 1]", altruism_weight=w)


@pytest.mark.parametrize("teams", [((0,), (0,)), ((0,),), ((0, 1), (2,)), ((0,), ())])
def test_teams_that_do_not_partition_the_agents_are_rejected(teams):
    """Every agent in exactly one non-empty team."""
    regions = tuple(Region((2 + 4 * k, 2), 1, 1) for k in range(len(teams)))
    invalid("teams = |partition the agents 0..1", teams=teams, regions=regions)


def test_region_count_must_match_the_teams():
    """One selfish region per team."""
    invalid("regions = '1 regions'|one region per team (2 teams)", regions=(Region((11, 5), 3, 3),))


def test_unknown_setting_is_rejected():
    """The setting is "mg" or "mmdp"."""
    invalid("setting = 'coop'|['mg', 'mmdp']", setting="coop")


def test_config_is_immutable():
    """A frozen dataclass: fields cannot be reassigned; replace() makes a validated copy."""
    cfg = GameConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.alpha = 0.3  # type: ignore[misc]
    assert cfg.replace(alpha=0.3).alpha == 0.3
    with pytest.raises(ConfigError, match="alpha"):
        cfg.replace(alpha=3.0)


# ---- scenario files and names -----------------------------------------------------------------
def test_unknown_keys_in_scenario_data_are_rejected_with_a_suggestion():
    """A typo names the key and suggests the close field."""
    with pytest.raises(ConfigError, match="'alpah' \\(did you mean 'alpha'\\?\\)"):
        config_from_dict({"alpah": 0.2})


def test_unknown_keys_in_a_scenario_file_are_rejected(tmp_path):
    """A user's .yaml file is validated like a shipped one."""
    path = tmp_path / "mine.yaml"
    path.write_text("n: 15\nhorizn: 50\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="'horizn' \\(did you mean 'horizon'\\?\\)"):
        load_scenario(path)


def test_a_users_scenario_file_loads_under_its_stem(tmp_path):
    """``myscenario.yaml`` needs no code: its name is the file's stem."""
    path = tmp_path / "myscenario.yaml"
    path.write_text("alpha: 0.2\n", encoding="utf-8")
    cfg = load_scenario(path)
    assert cfg.name == "myscenario" and cfg.alpha == 0.2


def test_unknown_scenario_name_suggests_close_names():
    """A misspelt scenario lists the close shipped names."""
    with pytest.raises(ConfigError, match="scenario = 'scenaro1'.*Did you mean 'scenario1'"):
        load_scenario("scenaro1")


def test_unknown_scenario_name_without_close_match_lists_all():
    """With no close name the message still lists the shipped scenarios."""
    with pytest.raises(ConfigError, match="Shipped scenarios: agents4"):
        load_scenario("zzz")


def test_overrides_are_validated_like_the_file():
    """Bad values and unknown keys in overrides fail the same way."""
    with pytest.raises(ConfigError, match="beta = 1.5"):
        load_scenario("scenario1", beta=1.5)
    with pytest.raises(ConfigError, match="'gama' \\(did you mean 'gamma'\\?\\)"):
        load_scenario("scenario1", gama=0.9)
    assert load_scenario("scenario1", setting="mmdp").setting == "mmdp"


def test_scenario_names_lists_every_row_of_the_table():
    """Every row of scenarios.md ships (w0.0 ... w0.8 expanded), and the w = 1 control."""
    assert scenario_names() == SCENARIOS


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_shipped_scenario_round_trips_through_to_dict(name):
    """``config_from_dict(cfg.to_dict())`` gives the same config."""
    cfg = load_scenario(name)
    d = cfg.to_dict()
    assert config_from_dict({k: v for k, v in d.items() if k != "name"}, name=d["name"]) == cfg


def rect(cx: int, cy: int, w: int, h: int) -> Region:
    """A region from the table's notation: center (cx, cy), w x h."""
    return Region((cx, cy), w, h)


S1 = (rect(11, 5, 3, 3), rect(11, 12, 3, 3))
S3 = (rect(3, 7, 5, 3), rect(11, 7, 3, 5))
TABLE = {
    # name: (n, teams, regions, starts, {changed fire parameters})
    "scenario1": (15, ((0,), (1,)), S1, ((11, 5), (11, 12)), {}),
    "scenario2": (15, ((0,), (1,)), (rect(11, 5, 5, 5), rect(11, 12, 5, 5)), ((11, 5), (11, 12)), {}),
    "scenario3": (15, ((0,), (1,)), S3, ((3, 7), (11, 7)), {}),
    "scenario4": (15, ((0,), (1,)), S3, ((3, 7), (11, 7)), {"delta_beta": 0.5}),
    "scenario5": (15, ((0,), (1,)), S3, ((3, 7), (11, 7)), {"alpha": 0.17, "beta": 0.91}),
    "agents4": (15, ((0, 1), (2, 3)), S1, ((10, 5), (12, 5), (10, 12), (12, 12)), {"alpha": 0.17}),
    "agents6": (
        20,
        ((0, 1), (2, 3), (4, 5)),
        (rect(15, 4, 3, 3), rect(15, 15, 3, 3), rect(4, 9, 3, 3)),
        ((14, 4), (16, 4), (14, 15), (16, 15), (3, 9), (5, 9)),
        {"alpha": 0.17},
    ),
    "agents8": (
        20,
        ((0, 1, 2, 3), (4, 5, 6, 7)),
        (rect(15, 4, 3, 3), rect(15, 15, 3, 3)),
        ((14, 3), (16, 3), (14, 5), (16, 5), (14, 14), (16, 14), (14, 16), (16, 16)),
        {"alpha": 0.19},
    ),
    "windy1": (15, ((0,), (1,)), S1, ((11, 5), (11, 12)), {"wind": Wind(0.2, 0.15, 0.1)}),
    "authors-train": (15, ((0,), (1,)), (rect(7, 7, 3, 3), rect(13, 1, 3, 3)), ((7, 7), (13, 1)), {}),
    **{
        f"scenario1-w{w}": (15, ((0,), (1,)), S1, ((11, 5), (11, 12)), {"altruism_weight": w})
        for w in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)  # 1.0: the control beside the table's rows
    },
}
DEFAULTS = dict(
    alpha=0.15, beta=0.9, delta_beta=0.7, fire_size=3, horizon=100, gamma=0.99, altruism_weight=0.2, wind=None
)


@pytest.mark.parametrize("name", sorted(TABLE))
def test_shipped_scenario_matches_its_row_of_the_table(name):
    """Sizes, teams, regions, starts and fire parameters as in scenarios.md."""
    n, teams, regions, starts, changed = TABLE[name]
    cfg = load_scenario(name)
    assert (cfg.n, cfg.n_agents, cfg.teams, cfg.regions, cfg.agent_starts) == (
        n,
        len(starts),
        teams,
        regions,
        starts,
    )
    for key, value in {**DEFAULTS, **changed}.items():
        assert getattr(cfg, key) == value, key
    assert cfg.setting == "mg" and cfg.name == name
