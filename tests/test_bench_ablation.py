"""``avlib bench ablation``: each setting switches exactly one factor of params.yaml's authors' protocol back, and the
command trains, resumes and tabulates its runs (tiny scale, on the plane trace)."""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from test_train import _one_thread, tiny_params  # noqa: F401 - the autouse fixture: one torch thread, here too
from vista_fixtures import frame_cache_dir, write_tiny_trace  # noqa: F401

from avlib import config, paths
from avlib.algos.base import TrainingDiverged
from avlib.bench import ablation, ablation_settings
from avlib.schema import ParamsError, to_data
from avlib.train import loop, run_spec
from avlib.train.lock import RunLock

SECTIONS = {"env": ("env_kwargs.", "max_episode_steps"), "algos": ("algo_config.",), "models": ("policy_head.",),
            "protocol": ("protocol.",)}
"""Where each section of a suite's overrides lands in a run's spec (RunSpec.to_data)."""


def _leaves(data: object, prefix: str = "") -> dict[str, object]:
    if isinstance(data, dict):
        return {k: v for key, value in data.items() for k, v in _leaves(value, f"{prefix}{key}.").items()}
    return {prefix.removesuffix("."): data}


def _spec(params: config.Params, algo: str, setting: ablation_settings.Setting) -> dict[str, object]:
    base = ablation_settings.BASE_MODELS[algo]
    return _leaves(ablation_settings.setting_spec(params, algo, base, setting, 0, 100, ["trace"]).to_data())


@pytest.mark.parametrize("algo", ["ppo", "a2c"])
def test_each_setting_switches_exactly_one_factor_of_params_yaml_back(algo: str) -> None:
    params = config.load()
    every = {s.name: s for s in ablation_settings.settings(algo, ablation_settings.BASE_MODELS[algo])}
    authors = _spec(params, algo, every.pop(ablation_settings.AUTHORS))
    previous = every.pop(ablation_settings.PREVIOUS)

    def changed(setting: ablation_settings.Setting) -> set[str]:
        spec = _spec(params, algo, setting)
        return {k for k in spec.keys() | authors.keys() if spec.get(k) != authors.get(k)}

    factors = {name: changed(s) for name, s in every.items() if not s.note}
    assert (ablation_settings.NETWORK in factors) == (algo == "a2c")  # PPO with the authors' CNN is a GPU job
    for name, keys in factors.items():
        assert keys, f"{name} changes nothing"
        if name == ablation_settings.NETWORK:
            assert "model" in keys and all(k.startswith(("model", "env_kwargs.obs")) for k in keys), keys
            continue
        factor = next(f for f in ablation_settings.FACTORS if f.name == name)
        sections = {key.partition(".")[0] for key in factor.paths(algo)}
        assert all(k.startswith(tuple(p for s in sections for p in SECTIONS[s])) for k in keys), (name, keys)
    names = list(factors)
    for i, a in enumerate(names):  # one factor each: no spec value is switched by two settings
        for b in names[i + 1:]:
            assert not factors[a] & factors[b], (a, b, factors[a] & factors[b])
    # Together the factors are the whole gap; the network setting trains the authors' CNN, previous keeps the base's.
    assert previous.model == authors["model"] == "cnn"
    assert set().union(*(keys for name, keys in factors.items() if name != ablation_settings.NETWORK)) == \
        changed(previous)
    # Each switched env value is the top-level one, and `previous` is the vista_text suite's run exactly.
    top = to_data(params.envs["vista"])
    for factor in ablation_settings.FACTORS:
        spec = _spec(params, algo, every[factor.name])
        for key in (k.partition(".")[2] for k in factor.paths(algo) if k.startswith("env.")):
            assert spec[f"env_kwargs.{key}"] == top[key] != authors[f"env_kwargs.{key}"], (factor.name, key)
    text = params.for_suite(ablation_settings.PREVIOUS_SUITE)
    lr = ablation_settings.learning_rate(params, algo, ablation_settings.BASE_MODELS[algo])
    reading = run_spec(text, text.envs["vista"].id, algo, previous.model, 0, episodes=100, traces=["trace"], lr=lr,
                       task="vista")
    assert _spec(params, algo, previous) == _leaves(reading.to_data())


def test_the_network_setting_swaps_the_authors_network_and_avlibs_unless_it_is_a_gpu_job() -> None:
    def network(algo: str, base: str) -> tuple[str, str]:
        setting = ablation_settings.network_setting(algo, base)
        return setting.model, setting.note

    assert network("a2c", "cnn") == ("cnn_authors", "")  # the default base: the authors' CNN is the other network
    assert network("a2c", "cnn_authors") == ("cnn", "")
    assert network("ppo", "cnn_authors") == ("cnn", "")
    model, note = network("ppo", "cnn")
    assert model == "cnn_authors" and note.startswith("left out: PPO with the authors' CNN is a GPU job")
    model, note = network("a2c", "resnet50")
    assert model == "resnet50" and note.startswith("left out: resnet50 is neither")
    assert all(ablation_settings.BASE_MODELS[algo] == "cnn" for algo in ablation_settings.ALGOS)


def _without(params: config.Params, section: str, key: str) -> config.Params:
    data = config.dump(params)
    import yaml

    raw = yaml.safe_load(data)
    raw["suites"]["vista"]["overrides"][section].pop(key)
    return config.parse(raw)


def test_a_factor_params_yaml_no_longer_overrides_or_an_override_no_factor_switches_is_one_line() -> None:
    params = config.load()
    ablation_settings.check_factors(params, ["ppo", "a2c", "reinforce"])
    with pytest.raises(ParamsError, match=r"has no env\.reward_floor, which the ablation's factor 'reward_floor'"):
        ablation_settings.check_factors(_without(params, "env", "reward_floor"), ["ppo"])
    params.suites["vista"].overrides.env["road_width"] = 3.5
    with pytest.raises(ParamsError, match=r"suites\.vista\.overrides\.env\.road_width: no factor") as err:
        ablation_settings.check_factors(params, ["ppo"])
    assert "\n" not in str(err.value)


def test_the_ablation_checkpoints_are_ignored_by_git() -> None:
    if not (paths.ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout")
    names = ["bench/ablation/a2c/authors/seed0/checkpoint.pt", "bench/ablation/a2c/authors/seed0/train.lock",
             "bench/ablation/a2c/authors/seed0/episodes.csv"]
    out = subprocess.run(["git", "check-ignore", "--no-index", *names], cwd=paths.ROOT, capture_output=True, text=True)
    assert out.stdout.split() == names[:2]


def _args(**overrides) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    ablation.add_arguments(parser)
    args = parser.parse_args([])
    vars(args).update(overrides)
    return args


def _tiny_trace_and_params(tmp_path: Path) -> tuple[Path, Path]:
    """A trace of 96 m (the obstacle and 5 s of road ahead) and a tiny params.yaml, one A2C worker."""
    trace = write_tiny_trace(tmp_path / "trace", n=240, speed=12.0)
    params_file = tmp_path / "params.yaml"
    tiny = tiny_params()
    tiny.profile = "smoke"  # episodes of at most 60 steps, under every setting
    tiny.algos.a2c.num_envs = 1
    params_file.write_text(config.dump(tiny))
    return trace, params_file


def _children_in_process(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Run each child (``--one``) in this process, where it sees the test's frame cache; the list collects their
    ``--one`` values in the order they started."""
    started: list[str] = []
    spawn = subprocess.run

    def in_process(cmd, check=False, **kwargs):
        if "--one" not in cmd:
            return spawn(cmd, check=check, **kwargs)
        parser = argparse.ArgumentParser()
        ablation.add_arguments(parser)
        child = parser.parse_args(cmd[3:])
        started.append(child.one)
        return subprocess.CompletedProcess(cmd, ablation.run(child))

    monkeypatch.setattr(ablation.subprocess, "run", in_process)
    return started


def test_the_ablation_trains_each_setting_resumes_and_writes_its_table(frame_cache_dir: Path, tmp_path: Path,  # noqa: F811
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    trace, params_file = _tiny_trace_and_params(tmp_path)
    started = _children_in_process(monkeypatch)
    episode = loop.Trainer._episode

    def diverging(self):  # seed 1 diverges in its second row
        if self.spec.seed == 1 and self.episode == 1:
            raise TrainingDiverged("non-finite loss")
        return episode(self)

    monkeypatch.setattr(loop.Trainer, "_episode", diverging)
    out = tmp_path / "ablation"
    # avlib's (tiny) AC-ViT as A2C's base: its network setting, the authors' AC-ViT, is a GPU job and left out.
    args = _args(algo=["a2c"], seeds=[0, 1], rows=2, settings=["authors", "network"], eval_episodes=1, jobs=1,
                 base_model=["a2c=vit"], trace=[str(trace)], params=str(params_file), out=out)
    assert ablation.run(args) == 0
    assert started == ["a2c:authors:0", "a2c:authors:1"]
    with open(out / "ablation.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # The seeds' common rows: seed 1 diverged after one, a result of the setting that a rerun would only repeat.
    assert [(r["setting"], r["model"], r["rows"]) for r in rows] == [("authors", "vit", "1"),
                                                                     ("network", "vit_authors", "")]
    assert rows[1]["note"] == "left out: A2C with the authors' AC-ViT is a GPU job" and rows[1]["yardstick_return"] == ""
    row = rows[0]
    assert row["note"] == "seed 1 diverged after 1 row" and row["pearson_r"] == ""  # one row: no r
    assert float(row["yardstick_steps"]) >= 1 and 0.0 <= float(row["yardstick_crash_share"]) <= 1.0
    assert float(row["s_per_row"]) > 0
    folder, other = out / "a2c" / "authors" / "seed0", out / "a2c" / "authors" / "seed1"
    stick = json.loads((folder / "yardstick.json").read_text())
    assert len(stick["episodes"]) == len(stick["zero_own"]) == 1 and stick["rows"] == 2 and "diverged" not in stick
    assert stick["zero_own"] == stick["zero_authors"]  # the authors' setting is its own yardstick environment
    assert json.loads((other / "yardstick.json").read_text())["diverged"] == "non-finite loss"
    assert json.loads((other / "run.json").read_text())["status"] == "diverged" and ablation.is_done(other, 2, 1)
    zero = [json.loads((f / "yardstick.json").read_text())["zero_own"][0]["return"] for f in (folder, other)]
    assert float(row["zero_return"]) == pytest.approx(sum(zero) / 2)
    spec = json.loads((folder / "run.json").read_text())["spec"]
    assert spec["protocol"]["rows"] == "authors" and spec["env_kwargs"]["start_seed"] == 47  # params' vista suite
    text = (out / "ablation.md").read_text()
    assert "`avlib bench ablation --algo a2c --seeds 0 1 --rows 2 --settings authors network --base-model a2c=vit" in text
    assert (out / "ablation.png").is_file() and (folder / "checkpoint.pt").is_file()
    # A complete run is skipped; more rows, or a yardstick of other size, train or drive again.
    assert ablation.is_done(folder, 2, 1) and not ablation.is_done(folder, 3, 1)
    assert not ablation.is_done(folder, 2, 2)


def test_a_run_another_process_trains_is_left_to_it_and_the_table_waits(frame_cache_dir: Path, tmp_path: Path,  # noqa: F811
                                                                       monkeypatch: pytest.MonkeyPatch,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    trace, params_file = _tiny_trace_and_params(tmp_path)
    _children_in_process(monkeypatch)
    out = tmp_path / "ablation"
    held, other = out / "a2c" / "authors" / "seed0", out / "a2c" / "authors" / "seed1"
    lock = RunLock(held)  # another ablation command training seed 0
    try:
        args = _args(algo=["a2c"], seeds=[0, 1], rows=2, settings=["authors"], eval_episodes=1, jobs=1,
                     trace=[str(trace)], params=str(params_file), out=out)
        assert ablation.run(args) == ablation.BUSY
    finally:
        lock.release()
    printed = capsys.readouterr().out
    assert f"{held}: another avlib train (pid {os.getpid()}) is writing this run folder" in printed
    assert f"1 run(s) left to the process training them ({held}); rerun the command when they finish" in printed
    assert "failed" not in printed and printed.count(str(held)) == 2  # the folder once in each line, not twice in one
    assert ablation.is_done(other, 2, 1)  # the free run trained
    assert not any(held.iterdir())  # the held one untouched (its lock gone with its holder)
    assert not (out / "ablation.csv").exists()  # the table waits for every run


def test_a_missing_trace_is_one_line_before_any_run_starts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ablation.subprocess, "run", lambda *a, **k: pytest.fail("a run started"))
    args = _args(algo=["ppo"], seeds=[0], rows=2, settings=["authors"], trace=[str(tmp_path / "nowhere")],
                 out=tmp_path / "out")
    with pytest.raises(FileNotFoundError, match="--trace .*nowhere: no such trace folder"):
        ablation.run(args)
    assert not (tmp_path / "out").exists()


def test_an_unknown_setting_or_base_model_is_one_line() -> None:
    with pytest.raises(ValueError, match="--settings 'floor' is not a setting; choose from authors, "):
        ablation_settings.selected("ppo", "cnn", ["floor"])
    with pytest.raises(ValueError, match="--base-model 'sac=cnn': write ALGO=MODEL"):
        ablation_settings.base_models(["sac=cnn"])
