"""The protocol on the tiny image env: every (algo, model) pair trains, runs are deterministic, NaN stops a run."""

from __future__ import annotations

import csv
import itertools
import json
import re
from pathlib import Path

import pytest
import torch
from image_env import ENV_ID

from avlib import config
from avlib.algos import ALGORITHMS, algorithm_class
from avlib.algos.base import TrainingDiverged
from avlib.models import NETWORKS
from avlib.train import Trainer, loop, records, run_spec, train
from avlib.train import checkpoint as ckpt
from avlib.train.records import TIME_COLUMNS, columns

SIZES = {"cnn": 64, "vit": 32, "resnet50": 32, "cnn_authors": 16, "vit_authors": 32}
PAIRS = list(itertools.product(ALGORITHMS, NETWORKS))
"""Every registered pair, the protocol's six and the other three."""


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    # The test machine's cores are shared; one thread is faster and leaves the others alone.
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def tiny_params() -> config.Params:
    """Small networks and short rollouts, so each pair trains in a second or two."""
    params = config.load()
    vit = params.models.vit
    vit.patch_size, vit.embed_dim, vit.depth, vit.num_heads, vit.head_hidden = 8, 32, 1, 2, 64
    params.models.cnn.head_hidden = 32
    params.models.resnet50.head_hidden = 32
    params.models.cnn_authors.fc_hidden = 16
    tiny = params.models.vit_authors
    tiny.patch_size, tiny.dim, tiny.depth, tiny.heads, tiny.dim_head, tiny.mlp_dim = 8, 32, 1, 2, 8, 64
    params.algos.a2c.vector, params.algos.a2c.n_steps = "sync", 5
    params.algos.ppo.n_steps, params.algos.ppo.epochs, params.algos.ppo.minibatch_size = 8, 2, 4
    for name in ("sac", "td3", "ddpg"):
        cfg = getattr(params.algos, name)
        cfg.buffer_size, cfg.learning_starts, cfg.batch_size = 64, 5, 8
    params.protocol.checkpoint_every = 1
    return params


def spec_for(algo: str, model: str, seed: int = 0, episodes: int = 2, params: config.Params | None = None, **env):
    kwargs = {"height": SIZES[model], "width": SIZES[model], "max_steps": 12, **env}
    return run_spec(params or tiny_params(), ENV_ID, algo, model, seed, episodes=episodes, env_kwargs=kwargs)


def read_rows(path: Path, drop_time: bool = True) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if not (drop_time and k in TIME_COLUMNS)} for r in rows]


@pytest.mark.parametrize(("algo", "model"), PAIRS)
def test_every_pair_trains_and_writes_a_valid_run(tmp_path: Path, algo: str, model: str) -> None:
    out = tmp_path / "run"
    csv_path = train(spec_for(algo, model), out, device="cpu", progress=False)
    with open(csv_path, newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == columns(algorithm_class(algo).diagnostics)
        rows = list(reader)
    assert [r["episode"] for r in rows] == ["1", "2"]
    for r in rows:
        assert float(r["eval_steps"]) >= 1 and 0.0 < float(r["eval_completion"]) <= 1.0
        assert r["eval_terminal"] in ("out_of_lane", "time_limit")
        assert int(r["updates"]) >= 1 and float(r["grad_norm"]) > 0
        if algorithm_class(algo).collector == "rollout":
            assert (r["value_loss"] == "") == (algo == "reinforce")
            assert (r["clip_frac"] != "") == (algo == "ppo")
        else:
            assert r["critic_loss"] != "" and r["q_mean"] != ""
            assert (r["alpha"] != "") == (algo == "sac")
    assert int(rows[1]["env_steps"]) > int(rows[0]["env_steps"])
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and meta["spec"]["algo"] == algo and meta["device"] == "cpu"
    assert meta["environment"]["torch"] == torch.__version__
    simd = meta["environment"]["cpu_simd"]  # what a bit-identical rerun needs alike (README "Reproducibility")
    assert simd["torch"] == torch.backends.cpu.get_cpu_capability() and isinstance(simd["numpy"], list)
    state = ckpt.load(out / "checkpoint.pt", torch.device("cpu"))
    assert state["episode"] == 2 and len(state["rows"]) == 2


def test_a2c_runs_three_workers(tmp_path: Path) -> None:
    train(spec_for("a2c", "cnn", episodes=1), tmp_path / "r", device="cpu", progress=False)
    row = read_rows(tmp_path / "r" / "episodes.csv")[0]
    assert int(row["train_episodes"]) >= 3 and int(row["train_steps"]) % 3 == 0


@pytest.mark.parametrize(("algo", "model"), [(a, "cnn") for a in ALGORITHMS])
def test_same_seed_gives_identical_csv(tmp_path: Path, algo: str, model: str) -> None:
    runs = [read_rows(train(spec_for(algo, model, seed=s, episodes=3), tmp_path / f"{i}", device="cpu", progress=False))
            for i, s in enumerate([7, 7, 8])]
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_progress_lines_come_at_checkpoints_and_when_episodes_are_slow(tmp_path: Path, capsys, monkeypatch) -> None:
    params = tiny_params()
    params.protocol.checkpoint_every = 10
    train(spec_for("reinforce", "cnn", episodes=3, params=params), tmp_path / "fast", device="cpu", progress="lines")
    assert re.findall(r"episode (\d)/3, eval return", capsys.readouterr().out) == ["3"]  # the last checkpoint only
    monkeypatch.setattr(loop, "PROGRESS_LINE_EVERY_S", 0.0)  # every episode is "slow"
    train(spec_for("reinforce", "cnn", episodes=3, params=params), tmp_path / "slow", device="cpu", progress="lines")
    assert re.findall(r"episode (\d)/3, eval return", capsys.readouterr().out) == ["1", "2", "3"]


def test_bf16_precision_is_fixed_by_the_seed_too_and_differs_from_fp32(tmp_path: Path) -> None:
    params = tiny_params()
    params.models.precision = "bf16"
    runs = [read_rows(train(spec_for("ppo", "cnn", seed=7, episodes=3, params=params), tmp_path / f"{i}", device="cpu",
                            progress=False)) for i in range(2)]
    assert runs[0] == runs[1]
    fp32 = read_rows(train(spec_for("ppo", "cnn", seed=7, episodes=3), tmp_path / "fp32", device="cpu", progress=False))
    assert fp32 != runs[0]


def test_nan_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "nan"
    # max_steps 12 with can_fail off: episode 1 is clean, NaN rewards start at the 15th training step.
    spec = spec_for("ppo", "cnn", episodes=4, can_fail=False, nan_reward_at=15)
    with pytest.raises(TrainingDiverged, match="NaN|nan"):
        train(spec, out, device="cpu", progress=False)
    state = ckpt.load(out / "checkpoint.pt", torch.device("cpu"))
    assert state["episode"] == 1
    assert all(torch.isfinite(v).all() for v in state["policy"].values() if v.is_floating_point())
    assert len(read_rows(out / "episodes.csv")) == 1
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "diverged" and "nan" in meta["error"].lower()


def test_refuses_to_overwrite_and_checks_settings_on_resume(tmp_path: Path) -> None:
    out = tmp_path / "r"
    train(spec_for("ppo", "cnn", episodes=1), out, device="cpu", progress=False)
    with pytest.raises(ValueError, match="already holds a run"):
        Trainer(spec_for("ppo", "cnn", episodes=1), out, device="cpu")
    with pytest.raises(ValueError, match="different settings.*seed"):
        Trainer(spec_for("ppo", "cnn", seed=3, episodes=2), out, device="cpu", resume=True)


def test_in_process_resume_extends_a_finished_run_identically(tmp_path: Path) -> None:
    full = read_rows(train(spec_for("a2c", "cnn", episodes=3), tmp_path / "full", device="cpu", progress=False))
    train(spec_for("a2c", "cnn", episodes=2), tmp_path / "part", device="cpu", progress=False)
    resumed = read_rows(train(spec_for("a2c", "cnn", episodes=3), tmp_path / "part", device="cpu", resume=True,
                              progress=False))
    assert resumed == full


def test_run_json_lists_each_sitting_with_the_commit_it_started_from(tmp_path: Path, monkeypatch) -> None:
    calls = iter(range(100))
    monkeypatch.setattr(records, "_git_commit", lambda: f"commit{next(calls)}")  # a new commit at every look
    out = tmp_path / "r"
    train(spec_for("a2c", "cnn", episodes=2), out, device="cpu", progress=False)
    first = json.loads((out / "run.json").read_text())
    assert [(s["first_episode"], s["environment"]["git_commit"]) for s in first["sittings"]] == [(1, "commit0")]
    assert first["environment"]["git_commit"] == "commit0"  # the commit it started from, not the last write's
    train(spec_for("a2c", "cnn", episodes=3), out, device="cpu", resume=True, progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert [(s["first_episode"], s["environment"]["git_commit"]) for s in meta["sittings"]] == [(1, "commit0"),
                                                                                                 (3, "commit1")]
    assert meta["environment"]["git_commit"] == "commit1" and meta["sittings"][1]["device"] == "cpu"


def test_commit_is_dirty_only_for_changes_to_the_code(tmp_path: Path, monkeypatch) -> None:
    import subprocess

    from avlib import paths

    def git(*args: str) -> None:
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args], check=True,
                       capture_output=True)

    (tmp_path / "avlib").mkdir()
    (tmp_path / "avlib" / "m.py").write_text("x = 1\n")
    (tmp_path / "dvc.lock").write_text("a\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-q", "-m", "c")
    monkeypatch.setattr(paths, "ROOT", tmp_path)
    head = records._git_commit()
    assert head and len(head) == 40
    (tmp_path / "dvc.lock").write_text("b\n")  # a pipeline rewrites this as its stages finish
    assert records._git_commit() == head
    (tmp_path / "avlib" / "m.py").write_text("x = 2\n")
    assert records._git_commit() == head + "-dirty"


def test_bad_inputs_get_clear_errors() -> None:
    with pytest.raises(ValueError, match="--algo 'dqn'"):
        spec_for("dqn", "cnn")
    with pytest.raises(ValueError, match="cnn: observation 32x32 is too small"):
        Trainer(spec_for("ppo", "cnn", height=32, width=32), "/nonexistent-never-written", device="cpu")
    with pytest.raises(ValueError, match="--episodes is required"):
        run_spec(tiny_params(), ENV_ID, "ppo", "cnn", 0)


def test_rollout_from_a_run_folder_replays_the_final_evaluation(tmp_path: Path) -> None:
    from avlib import seeding
    from avlib.rollout import rollout

    spec = spec_for("ppo", "cnn", seed=3)
    out = tmp_path / "run"
    last = read_rows(train(spec, out, device="cpu", progress=False))[-1]
    protocol = spec.protocol
    seed = seeding.eval_seed(3, spec.episodes - 1, protocol.eval_seed_offset, 0, protocol.eval_episodes)
    episode = rollout(out, seed=seed, frame_every=3, env_id=ENV_ID)  # a test env: the caller names it
    # The rebuilt policy and env drive exactly the last evaluation episode the trainer recorded.
    assert episode.steps == int(float(last["eval_steps"]))
    assert episode.total_reward == pytest.approx(float(last["eval_return"]), rel=1e-6)
    assert episode.terminal == last["eval_terminal"]
    # Every third state from the reset on, and the final state always.
    assert len(episode.frames) == -(-episode.steps // 3) + 1
    assert all(f.ndim == 3 and f.shape == episode.frames[0].shape for f in episode.frames)


def test_avlib_train_suite_takes_that_suites_settings(tmp_path: Path) -> None:
    """``avlib train --suite vista`` trains under the paper suite's overrides (the authors' protocol); without it the
    top-level settings. One PPO run of one row on the tiny image env."""
    from avlib import cli

    kwargs = json.dumps({"height": 64, "width": 64, "max_steps": 12})
    for suite, out in ((["--suite", "vista"], tmp_path / "authors"), ([], tmp_path / "top")):
        assert cli.main(["train", "--env", ENV_ID, "--algo", "ppo", "--model", "cnn", "--seed", "0", "--episodes", "1",
                         "--out", str(out), "--env-kwargs", kwargs, "--threads", "1", "--no-progress", *suite]) == 0
    authors, top = (json.loads((tmp_path / name / "run.json").read_text())["spec"] for name in ("authors", "top"))
    assert (authors["algo_config"]["n_steps"], authors["algo_config"]["value_loss"]) == (20, "smooth_l1")
    assert (authors["policy_head"]["head"], authors["protocol"]["rows"]) == ("authors", "authors")
    assert (top["algo_config"]["n_steps"], top["policy_head"]["head"], top["protocol"]["rows"]) == \
        (128, "softplus", "evaluation")
