"""The training benchmarks at tiny scale: avlib and Stable-Baselines3 really train the same network side by side."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import torch
from image_env import ENV_ID

from avlib.bench import common as bench_common
from avlib.bench import learning, train_speed

TINY = '{"height": 64, "width": 64, "max_steps": 12}'


@pytest.fixture(autouse=True)
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _args(module, **overrides) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    args = parser.parse_args(["--env", ENV_ID, "--algo", "ppo", "--model", "cnn", "--env-kwargs", TINY])
    for key, value in overrides.items():
        setattr(args, key, value)
    return args


@pytest.mark.parametrize("impl", ["avlib", "sb3"])
def test_bench_train_measures_both_implementations(impl: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger makes its folders
    args = _args(train_speed, steps=40, precision="bf16")
    result = train_speed._measure(args, impl)
    assert result["steps"] >= 40 and result["steps_per_s"] > 0 and result["updates"] > 0
    assert result["obs"] == "64x64x3"
    assert result["precision"] == ("bf16" if impl == "avlib" else "fp32")  # SB3 has no mixed precision
    assert not list(tmp_path.glob("SB3-*"))  # no stray log folder per run


def _tiny_replay_params(tmp_path: Path, algo: str) -> str | None:
    """A params file with a small replay buffer, warm-up and batch for an off-policy ``algo`` (None for others)."""
    from avlib import config

    if algo not in ("sac", "td3", "ddpg"):
        return None
    params = config.load()
    params.models.cnn.head_hidden = 32
    cfg = getattr(params.algos, algo)
    cfg.buffer_size, cfg.learning_starts, cfg.batch_size = 100, 10, 16
    (tmp_path / "params.yaml").write_text(config.dump(params))
    return str(tmp_path / "params.yaml")


@pytest.mark.parametrize(("algo", "impl"), [(a, i) for a in ("sac", "td3") for i in ("avlib", "sb3")])
def test_bench_train_times_off_policy_algorithms_in_both_implementations(tmp_path: Path, algo: str, impl: str) -> None:
    args = _args(train_speed, algo=algo, steps=30, params=_tiny_replay_params(tmp_path, algo))
    result = train_speed._measure(args, impl)
    assert result["steps"] >= 30 and result["steps_per_s"] > 0
    assert result["updates"] == 30 - 10 + (impl == "avlib")  # avlib updates at the 10th step already, SB3 after it


def test_bench_train_records_precision_rows_side_by_side(tmp_path: Path) -> None:
    base = {"env": ENV_ID, "obs": "64x64x3", "algo": "ppo", "model": "cnn", "impl": "avlib", "schedule": "steps",
            "steps": 40, "seconds": 2.0, "steps_per_s": 20.0, "cpu_s": 2.0, "steps_per_cpu_s": 20.0, "updates": 5,
            "peak_rss_mb": 500.0, "threads": 1, "device": "cpu", "repeats": 1}
    train_speed._record([{**base, "precision": "fp32"}], tmp_path)
    train_speed._record([{**base, "precision": "bf16", "steps_per_s": 30.0}], tmp_path)
    train_speed._record([{**base, "precision": "fp32", "settings": "algos.ppo.epochs=2", "steps_per_s": 40.0}], tmp_path)
    table = (tmp_path / "train_speed.md").read_text()
    assert "| avlib | fp32 | steps |  |" in table and "| avlib | bf16 |" in table and "| 30.0 |" in table
    assert "| avlib | fp32 | steps | algos.ppo.epochs=2 |" in table and "| 40.0 |" in table  # a row of its own


def test_set_changes_one_params_value_for_the_benchmark_and_leaves_the_file(tmp_path: Path) -> None:
    from avlib import config

    path = tmp_path / "params.yaml"
    path.write_text(config.dump(config.load()))
    before = path.read_text()
    args = _args(learning, algo="sac", params=str(path),
                 overrides=["algos.sac.batch_size=64", "algos.sac.train_freq=4", "models.cnn.head_hidden=32"])
    spec = bench_common.bench_spec(args, 0, 3)
    assert (spec.algos.sac.batch_size, spec.algos.sac.train_freq, spec.models.cnn.head_hidden) == (64, 4, 32)
    assert spec.algos.sac.gradient_steps == config.load().algos.sac.gradient_steps  # the rest as in the file
    assert path.read_text() == before
    assert bench_common.params_flags(args) == ["--params", str(path), "--set", "algos.sac.batch_size=64",
                                               "--set", "algos.sac.train_freq=4", "--set", "models.cnn.head_hidden=32"]


def test_set_reads_numbers_as_yaml_1_2_does() -> None:
    """``3e-4`` is a number (PyYAML alone reads it as text, for want of a dot), on the command line and in a file."""
    from avlib.schema import read_yaml

    params = bench_common.load_params(_args(learning, algo="sac", overrides=["algos.sac.alpha_lr=3e-4"]))
    assert params.algos.sac.alpha_lr == 3e-4
    assert read_yaml("a: 3e-4\nb: -2E+3\nc: 10\nd: e5\n", "x") == {"a": 3e-4, "b": -2000.0, "c": 10, "d": "e5"}


@pytest.mark.parametrize(("item", "named"), [
    ("algos.sac.batch_size=0", "algos.sac.batch_size"),  # out of range, by the schema
    ("algos.sac.batch_sise=64", "batch_sise"),  # no such key
    ("algos.sac.batch_size.x=1", "algos.sac.batch_size is a value"),
    ("algos.sac.batch_size", "write KEY=VALUE"),
    ("algos..batch_size=1", "write KEY=VALUE"),
    ("algos.sac.batch_size=[1", "--set algos.sac.batch_size=[1 line 1: not valid YAML"),
    ("algos.sac.alpha_lr=3e-4x", "algos.sac.alpha_lr"),  # text, where a number goes
])
def test_a_bad_set_value_is_one_line_naming_it(item: str, named: str) -> None:
    from avlib.schema import ParamsError

    with pytest.raises(ParamsError) as err:
        bench_common.load_params(_args(learning, algo="sac", overrides=[item]))
    assert named in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(("algo", "impl"), [("ppo", "avlib"), ("ppo", "sb3"), ("sac", "avlib"), ("sac", "sb3")])
def test_bench_learning_evaluates_after_every_training_episode(tmp_path: Path, algo: str, impl: str) -> None:
    args = _args(learning, algo=algo, episodes=3, params=_tiny_replay_params(tmp_path, algo))
    train = learning._run_avlib if impl == "avlib" else learning._run_sb3
    rows = train(args, 5)
    assert [r["episode"] for r in rows] == [1, 2, 3]
    assert all(r["impl"] == impl and r["seed"] == 5 and 1 <= r["eval_steps"] <= 12 for r in rows)
    steps = [r["env_steps"] for r in rows]
    assert steps == sorted(steps) and steps[0] >= rows[0]["train_steps"]
    def untimed(rs: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rs]

    assert untimed(train(args, 5)) == untimed(rows)  # one seed fixes the run, for both


def test_learning_summary_compares_seed_means_with_the_other_spread() -> None:
    def run(impl: str, seed: int, returns: list[float]) -> list[dict]:
        return [{"impl": impl, "precision": "fp32", "seed": seed, "episode": k + 1, "eval_return": r, "wall_s": 1.0 + k,
                 "env_steps": 10 * (k + 1)} for k, r in enumerate(returns)]

    rows = (run("avlib", 0, [0, 0, 100, 120]) + run("avlib", 1, [0, 0, 80, 60])
            + run("sb3", 0, [0, 0, 90, 110]) + run("sb3", 1, [0, 0, 200, 220]))
    summary = learning.summarize(rows, last=2)
    assert summary["avlib"]["seeds"] == {0: 110.0, 1: 70.0}
    assert summary["avlib"]["mean"] == 90.0 and (summary["avlib"]["min"], summary["avlib"]["max"]) == (70.0, 110.0)
    assert summary["sb3"]["mean"] == 155.0
    assert summary["avlib"]["no_worse"] is False  # 90 is below sb3's lowest seed (100)
    assert summary["sb3"]["no_worse"] is True
    assert summary["avlib"]["env_steps"] == {0: 40, 1: 40}


def test_bench_learning_reuses_a_finished_run_and_reruns_a_missing_one(tmp_path, monkeypatch) -> None:
    args = _args(learning, episodes=2, seeds=[0, 1], impl=["avlib"], jobs=1, out=str(tmp_path), name="check",
                 overrides=["algos.ppo.epochs=2"])
    work = tmp_path / ".check.runs"
    work.mkdir()
    kept = [{"impl": "avlib", "precision": "fp32", "seed": 0, "episode": e, "train_return": 1.0, "train_steps": 5,
             "eval_return": 7.0, "eval_steps": 5, "eval_terminal": "out_of_lane", "env_steps": 5 * e, "wall_s": 1.0}
            for e in (1, 2)]
    (work / "avlib-0-2.json").write_text(json.dumps(kept))
    started = []

    def fake_run(cmd, check):  # the child process: records what it would train, writes its rows
        started.append(cmd[cmd.index("--one") + 1])
        assert cmd[cmd.index("--set"):cmd.index("--set") + 2] == ["--set", "algos.ppo.epochs=2"]  # the child's settings
        path = cmd[cmd.index("--one") + 1].split(":", 2)[2]
        Path(path).write_text(json.dumps([dict(r, seed=1, eval_return=3.0) for r in kept]))

    monkeypatch.setattr(learning.subprocess, "run", fake_run)
    assert learning.run(args) == 0
    assert [s.split(":")[:2] for s in started] == [["avlib", "1"]]  # seed 0 came from its finished run
    assert not work.exists()  # removed once the results are written
    summary = (tmp_path / "learning_check.md").read_text()
    assert "0: 7.0, 1: 3.0" in summary and " --set algos.ppo.epochs=2 " in summary  # the command names its settings
