"""params.yaml <-> dataclasses: round trip, and one clear line for each kind of bad input."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from avlib import config, paths
from avlib.envs import tasks
from avlib.schema import ParamsError


@pytest.fixture(scope="module")
def data() -> dict:
    return yaml.safe_load(paths.PARAMS.read_text())


def test_repository_params_are_valid_and_match_the_paper(data: dict) -> None:
    params = config.parse(data)
    assert params.profile == "paper"
    assert params.episodes("vista") == 250 and params.episodes("racecar") == 500
    assert len(params.budget.seeds) == 4
    table1 = {(e.algo, e.model): e.lr for e in params.suite_experiments("vista")}
    assert table1 == {("reinforce", "cnn_authors"): 5e-5, ("a2c", "cnn_authors"): 5e-5, ("ppo", "cnn"): 5e-5,
                      ("a2c", "vit"): 5e-6, ("ppo", "vit"): 5e-6}
    text = {(e.algo, e.model): e.lr for e in params.suite_experiments("vista_text")}
    assert text == {("reinforce", "cnn"): 5e-5, ("a2c", "cnn"): 5e-5, ("ppo", "cnn"): 5e-5,
                    ("a2c", "vit"): 5e-6, ("ppo", "vit"): 5e-6}
    assert params.algos.ppo.clip == 0.2 and params.algos.a2c.num_envs == 3
    assert params.models.vit.patch_size == 16 and params.models.vit.head_hidden == 2048


def test_params_file_holds_every_key_of_the_schema(data: dict) -> None:
    """params.yaml spells out every parameter, so nothing hides in code defaults."""

    def keys(node: object, prefix: str = "") -> set[str]:
        if not isinstance(node, dict):
            return set()
        return set().union(*({f"{prefix}{k}"} | keys(v, f"{prefix}{k}.") for k, v in node.items()))

    assert keys(yaml.safe_load(config.dump(config.parse(data)))) == keys(data)
    assert set(data["envs"]) == set(tasks.TASKS)  # every registered task's settings, spelled out


def test_round_trip(data: dict) -> None:
    params = config.parse(data)
    assert config.parse(yaml.safe_load(config.dump(params))) == params


def test_profile_selects_budget_without_other_edits(tmp_path: Path) -> None:
    smoke = config.load(profile="smoke")
    paper = config.load()
    assert smoke.episodes("vista") < paper.episodes("vista")
    assert smoke.algos == paper.algos and smoke.experiments == paper.experiments


def _bad(data: dict, path: str, value: object) -> dict:
    bad = copy.deepcopy(data)
    node = bad
    *parents, leaf = path.split(".")
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    node[leaf] = value
    return bad


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("algos.ppo.clip", -0.2, "params.yaml: algos.ppo.clip: -0.2 is out of range (0.0, 1.0)"),
        ("algos.ppo.clipp", 0.1, "params.yaml: algos.ppo.clipp: unknown key; allowed keys are"),
        ("algos.a2c.num_envs", "three", "params.yaml: algos.a2c.num_envs: 'three' has the wrong type; expected an integer"),
        ("algos.a2c.num_envs", 2.5, "params.yaml: algos.a2c.num_envs: 2.5 has the wrong type"),
        ("algos.reinforce.normalize_returns", "yes", "algos.reinforce.normalize_returns: 'yes' has the wrong type"),
        ("models.vit.depth", 0, "params.yaml: models.vit.depth: 0 is out of range [1, 48]"),
        ("profile", "fast", "params.yaml: profile: 'fast' is not defined; choose one of paper, quick, smoke"),
        ("profiles.paper.seeds", [0, 0], "params.yaml: profiles.paper.seeds: [0, 0] lists a seed twice"),
        ("traces.size", [400], "params.yaml: traces.size: [400] must have exactly 2 items"),
        ("envs.vista.id", "avlib/Nope-v0", "params.yaml: envs.vista.id: 'avlib/Nope-v0' is not allowed"),
        ("algos.ppo.gamma", float("nan"), "params.yaml: algos.ppo.gamma: nan is out of range"),
    ],
)
def test_bad_values_name_the_key(data: dict, path: str, value: object, message: str) -> None:
    with pytest.raises(ParamsError) as err:
        config.parse(_bad(data, path, value))
    assert str(err.value).startswith("params.yaml: ") and message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["experiments"][0].update(suite="nope"),
         "experiments[0].suite: 'nope' is not defined in suites (vista, vista_text, vista_well_posed, vista_off_policy"),
        (lambda d: d["experiments"][17].update(suite="vista"),
         "experiments[17].suite: 'vista' already has runs on task 'vista'"),
        (lambda d: d["experiments"][0].update(task="nope"),
         "experiments[0].task: 'nope' is not a registered task (vista, vista_overtake, racecar)"),
        (lambda d: d["experiments"][0].update(algo="nope"), "experiments[0].algo: 'nope' is not registered; choose one of"),
        (lambda d: d["experiments"][2].update(substitute_for="nope"),
         "experiments[2].substitute_for: 'nope' is not registered; choose one of cnn, vit, resnet50"),
        (lambda d: d["analysis"].update(substitutes={"vista": {"ppo-cnn": "cnn_authors"}}),
         "analysis.substitutes: set substitute_for on the configuration's entry in experiments instead"),
        (lambda d: d["envs"].update(nope={}), "envs.nope: not a registered task (vista, vista_overtake, racecar)"),
        (lambda d: d["models"].update(clip_grad=["vit", "nope"]), "models.clip_grad: 'nope' is not a registered network"),
        (lambda d: d["suites"]["vista"]["episodes"].pop("smoke"),
         "suites.vista.episodes: no budget for profile 'smoke'"),
        # a comparison's suites must score on one scale
        (lambda d: d["analysis"]["comparisons"].update(c=["vista", "racecar"]),
         "analysis.comparisons.c: suite 'racecar' differs from 'vista' in its task"),
        (lambda d: d["analysis"]["comparisons"].update(c=["vista", "vista_well_posed"]),
         "analysis.comparisons.c: suite 'vista_well_posed' differs from 'vista' in its overrides"),
        (lambda d: d["suites"]["vista_off_policy"].update(convergence_bar=100.0),
         "suite 'vista_off_policy' differs from 'vista_well_posed' in its convergence_bar"),
        (lambda d: d["suites"]["vista_off_policy"]["episodes"].update(paper=50),
         "suite 'vista_off_policy' differs from 'vista_well_posed' in its paper budget"),
        (lambda d: d["analysis"]["comparisons"].update(vista=["vista_well_posed", "vista_off_policy"]),
         "analysis.comparisons.vista: 'vista' is also a suite's name"),
        (lambda d: d["analysis"]["comparisons"].update(c=["vista", "vista"]),
         "comparisons.c: ['vista', 'vista'] must name at least two different suites"),
        (lambda d: d["experiments"].append({"task": "vista", "suite": "vista_off_policy", "algo": "ppo", "model": "cnn"}),
         "analysis.comparisons.on_vs_off_policy_vista: configuration 'ppo-cnn' is in more than one of its suites"),
    ],
)
def test_suites_and_experiments_are_checked_together(data: dict, edit, message: str) -> None:
    bad = copy.deepcopy(data)
    edit(bad)
    with pytest.raises(ParamsError) as err:
        config.parse(bad)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_suite_is_data(data: dict) -> None:
    """A suite added in the file alone has its task, overrides, budget and bar."""
    more = copy.deepcopy(data)
    more["suites"]["vista_near"] = {"episodes": {"paper": 40, "quick": 3, "smoke": 1}, "convergence_bar": 80.0,
                                    "overrides": {"env": {"obstacle_distance_m": [30.0, 35.0]}}}
    more["experiments"].append({"task": "vista", "suite": "vista_near", "algo": "ppo", "model": "cnn", "lr": 1e-4})
    params = config.parse(more)
    assert params.suite_env_id("vista_near") == "avlib/VistaLaneObstacle-v0"
    assert params.for_suite("vista_near").envs["vista"].obstacle_distance_m == (30.0, 35.0)
    assert params.envs["vista"].obstacle_distance_m == (50.0, 60.0)
    assert params.episodes("vista_near") == 40 and params.experiment("vista_near", "ppo-cnn").lr == 1e-4
    from avlib.analysis.config import from_params

    cfg, lrs = from_params(params)
    assert cfg.bar("vista_near") == 80.0 and lrs[("vista_near", "ppo-cnn")] == 1e-4


def test_list_items_are_validated(data: dict) -> None:
    bad = copy.deepcopy(data)
    bad["profiles"]["quick"]["seeds"][1] = -1
    with pytest.raises(ParamsError, match=r"profiles\.quick\.seeds\[1\]: -1 is out of range"):
        config.parse(bad)


def test_experiment_keys_and_trials(data: dict) -> None:
    params = config.parse(data)
    assert params.experiment("vista", "ppo-vit").lr == 5e-6
    with pytest.raises(ParamsError, match="suite vista: configuration 'dqn-cnn' is not defined"):
        params.experiment("vista", "dqn-cnn")
    bad = copy.deepcopy(data)
    bad["experiments"][7]["algo"] = "a2c"
    with pytest.raises(ParamsError, match=r"experiments\[7\]: configuration 'a2c-cnn' is listed twice in suite "
                                          "'vista_well_posed'"):
        config.parse(bad)
    bad["experiments"][1]["algo"] = "dqn"
    with pytest.raises(ParamsError, match=r"experiments\[1\]\.algo: 'dqn' is not registered; choose one of reinforce"):
        config.parse(bad)
    smoke = config.parse(dict(data, profile="smoke"))
    assert [smoke.seed_of_trial(k) for k in params.protocol.trials] == [0, 1, None, None]
    bad = copy.deepcopy(data)
    bad["profiles"]["quick"]["seeds"] = [0, 1, 2, 3, 4]
    with pytest.raises(ParamsError, match="profiles.quick.seeds: .* has more seeds than protocol.trials"):
        config.parse(bad)


def test_unreadable_and_non_yaml_files(tmp_path: Path) -> None:
    with pytest.raises(ParamsError, match="cannot be read"):
        config.load(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("profile: [paper\n")
    with pytest.raises(ParamsError, match=r"broken.yaml line 2: not valid YAML \(expected"):
        config.load(broken)


def test_params_yaml_equals_the_schema_defaults_unless_a_comment_says_why() -> None:
    assert config.undocumented_differences(paths.PARAMS.read_text()) == []


def test_an_uncommented_difference_from_the_schema_default_is_found() -> None:
    text = paths.PARAMS.read_text()
    drifted = text.replace("  init_sigma: 0.03 ", "  init_sigma: 0.1  ", 1)
    assert drifted != text
    assert config.undocumented_differences(drifted) == ["models.init_sigma"]
    documented = drifted.replace("# initial Gaussian sigma", "# differs from the code default: initial sigma", 1)
    assert config.undocumented_differences(documented) == []
    nested = text.replace("      failure_penalty: 100.0", "      failure_penalty: 5.0", 1)
    assert config.undocumented_differences(nested) == ["envs.vista.well_posed.failure_penalty"]


def test_the_paper_suite_runs_the_authors_protocol_and_no_other_suite_does() -> None:
    """``suites.vista.overrides`` holds the authors' scripts' values (``../shared/reference/authors.md``); every
    other suite reads the top-level settings, today's readings."""
    params = config.load()
    authors = params.for_suite("vista")
    env = authors.envs["vista"]
    assert (env.collision_denominator, env.reward_floor, env.start_seed, env.rotation_limit, env.max_episode_steps) == \
        ("buffered", 0.0, 47, "heading", None)
    assert authors.models.head == "authors" and authors.protocol.rows == "authors"
    ppo = authors.algos.ppo
    assert (ppo.n_steps, ppo.epochs, ppo.minibatch_size, ppo.gamma, ppo.gae_lambda, ppo.ent_coef, ppo.vf_coef) == \
        (20, 10, 20, 0.9, 0.9, 0.01, 1.0)
    assert (ppo.value_loss, ppo.normalize_advantage, ppo.grad_clip, ppo.clip) == ("smooth_l1", False, "never", 0.2)
    assert (authors.algos.a2c.value_loss, authors.algos.a2c.gamma) == ("smooth_l1", 0.95)
    assert (authors.algos.reinforce.max_transitions, authors.algos.reinforce.max_grad_norm) == (300, 100.0)
    for suite in ("vista_text", "vista_well_posed", "vista_overtake", "racecar"):
        view = params.for_suite(suite)
        assert view.algos == params.algos and view.models == params.models and view.protocol == params.protocol
    assert params.for_suite("vista_text").envs == params.envs
    assert params.envs["vista"].collision_denominator == "car" and params.protocol.rows == "evaluation"


def test_suite_overrides_merge_into_their_sections_and_follow_later_edits(data: dict) -> None:
    more = copy.deepcopy(data)
    more["suites"]["vista_text"]["overrides"] = {"algos": {"ppo": {"epochs": 3}}, "models": {"cnn": {"gn_groups": 1}}}
    params = config.parse(more)
    view = params.for_suite("vista_text")
    assert view.algos.ppo.epochs == 3 and view.algos.ppo.n_steps == params.algos.ppo.n_steps == 128
    assert view.models.cnn.gn_groups == 1 and view.models.cnn.head_hidden == params.models.cnn.head_hidden
    assert params.algos.ppo.epochs == 10  # the top level is untouched
    params.models.precision = "bf16"  # a setting changed after loading (avlib train --precision) reaches the suite
    assert params.for_suite("vista_text").models.precision == "bf16"


def test_the_analysis_learns_what_each_suites_rows_log(data: dict) -> None:
    params = config.parse(data)
    assert params.analysis.row_logs["vista"] == "authors"
    assert {rows for suite, rows in params.analysis.row_logs.items() if suite != "vista"} == {"evaluation"}
    more = copy.deepcopy(data)
    more["analysis"]["row_logs"] = {"vista": "evaluation"}
    with pytest.raises(ParamsError, match=r"analysis.row_logs: set protocol.rows \(or suites"):
        config.parse(more)


def test_a_runs_learning_rate_is_its_suites_configurations(data: dict) -> None:
    from avlib.train.spec import experiment_lr

    more = copy.deepcopy(data)
    for exp in more["experiments"]:
        if exp["suite"] == "vista_text" and (exp["algo"], exp["model"]) == ("ppo", "cnn"):
            exp["lr"] = 3.0e-4  # the same pair in another suite of the same task, listed after the vista suite's
    params = config.parse(more)
    assert experiment_lr(params, "vista", "ppo", "cnn", suite="vista_text") == 3.0e-4
    assert experiment_lr(params, "vista", "ppo", "cnn", suite="vista") == 5.0e-5
    assert experiment_lr(params, "vista", "ppo", "cnn") == 5.0e-5  # no suite named: the task's first entry
    assert experiment_lr(params, "racecar", "ppo", "cnn") == 5.0e-5  # no entry of the task: any task's


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"reward": "well_posed"}, "suites.vista_text.overrides.reward: unknown key; allowed keys are env, algos, models, "
                                   "protocol"),
        ({"env": {"collision_denominator": "wheel"}}, "suites.vista_text.overrides.env.collision_denominator: 'wheel'"),
        ({"algos": {"ppo": {"epochs": 0}}}, "suites.vista_text.overrides.algos.ppo.epochs: 0"),
        ({"algos": {"nope": {}}}, "suites.vista_text.overrides.algos.nope: unknown key"),
        ({"models": {"clip_grad": ["nope"]}}, "suites.vista_text.overrides.models.clip_grad: 'nope' is not a registered"),
        ({"protocol": {"trials": [0]}}, "suites.vista_text.overrides.protocol.trials: one value serves every suite"),
        ({"protocol": {"rows": "episodes"}}, "suites.vista_text.overrides.protocol.rows: 'episodes'"),
    ],
)
def test_bad_suite_overrides_are_one_line(data: dict, overrides: dict, message: str) -> None:
    bad = copy.deepcopy(data)
    bad["suites"]["vista_text"]["overrides"] = overrides
    with pytest.raises(ParamsError) as err:
        config.parse(bad)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)
