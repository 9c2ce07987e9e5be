"""``avlib bench transfer``: a trained policy driven in avlib's env and in the real VISTA on the same seeds.

One REINFORCE-CNN policy is trained for one episode on a short analytic road trace (episodes capped at a few
steps). The resume and summary checks stand avlib's own env in for the real VISTA (fast, and it must agree
with avlib's ``vista`` convention exactly); the real-VISTA check is skipped unless the extra is installed.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from avlib import cli, paths
from avlib.analysis.stats import stratified_bootstrap_ci
from avlib.analysis.transfer import summary_table
from avlib.bench import transfer as tr
from avlib.columns import TRANSFER_FILES
from avlib.envs import VISTA_OBSTACLE
from avlib.envs.vista_real.compat import available

VISTA_OK, WHY_NOT = available()
STEPS = 6
"""Episode cap of the trained run (its env's ``max_episode_steps``), so a real-VISTA episode takes seconds."""


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder: REINFORCE-CNN, one training episode on an 8 s straight road; caches in the temp folder."""
    from road_trace import write_road_trace

    root = tmp_path_factory.mktemp("transfer")
    saved, paths.DATA = paths.DATA, root / "data"
    try:
        road = write_road_trace(root / "road", seconds=8.0, size=(200, 320), speed=20.0)
        run = root / "run"
        assert cli.main(["train", "--env", VISTA_OBSTACLE, "--algo", "reinforce", "--model", "cnn", "--seed", "0",
                         "--episodes", "1", "--out", str(run), "--trace", str(road), "--threads", "1", "--no-progress",
                         "--env-kwargs", json.dumps({"max_episode_steps": STEPS})]) == 0
        yield run
    finally:
        paths.DATA = saved


def _stand_in(run: Path, out: Path, episodes: int) -> list[Path]:
    """The transfer with avlib's own env (the run's settings, ``vista`` convention) in place of the real VISTA."""
    label = tr.run_label(run)
    return tr.transfer({label: run}, {label: tr.checkpoint(run)}, out, episodes, tr.CONVENTIONS,
                       real_env_id=VISTA_OBSTACLE)


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_rows_pair_every_episode_and_the_stand_in_agrees_with_its_convention(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    files = _stand_in(trained, out, episodes=3)
    rows = _rows(out / TRANSFER_FILES["episodes"])
    assert len(rows) == 3 * 3 and list(rows[0]) == tr.COLUMNS
    assert [(r["episode"], r["synthesis"], r["simulator"]) for r in rows[:3]] == \
        [("1", "vista", "avlib"), ("1", "exact", "avlib"), ("1", "-", "vista")]
    assert len({r["eval_seed"] for r in rows}) == 3 and all(0 < int(r["steps"]) <= STEPS for r in rows)
    by = {(r["episode"], r["synthesis"]): r for r in rows}
    for k in "123":  # same env, same convention, same seed: the same episode
        ours, theirs = by[k, "vista"], by[k, "-"]
        assert (ours["return"], ours["steps"], ours["terminal"], ours["lateral_abs_mean_m"]) == \
            (theirs["return"], theirs["steps"], theirs["terminal"], theirs["lateral_abs_mean_m"])
    summary = pd.read_csv(out / TRANSFER_FILES["summary"])
    assert list(summary["synthesis"]) == ["vista", "exact"]
    same = summary.iloc[0]
    assert same["difference"] == same["difference_low"] == same["difference_high"] == 0.0
    assert same["terminal_agreement"] == 1.0
    assert {p.name for p in files} == {"summary.csv", "summary.md", "returns.png", "returns.pdf"}
    assert "VISTA - avlib" in (out / TRANSFER_FILES["table"]).read_text()


def test_summary_matches_a_hand_computation() -> None:
    rng = np.random.default_rng(3)
    rows = []
    for k in range(1, 6):
        for synthesis, simulator in (("vista", "avlib"), ("exact", "avlib"), ("-", "vista")):
            rows.append({"run": "r", "seed": 0, "episode": k, "eval_seed": 100 + k, "synthesis": synthesis,
                         "simulator": simulator, "return": float(rng.uniform(0, 50)), "steps": int(rng.integers(5, 60)),
                         "terminal": ["crash", "out_of_lane"][int(k in (2, 4) and synthesis == "exact")],
                         "lateral_abs_mean_m": float(rng.uniform(0, 2))})
    episodes = pd.DataFrame(rows, columns=tr.COLUMNS)
    summary = summary_table(episodes).set_index("synthesis")
    real = episodes[episodes["simulator"] == "vista"]["return"].to_numpy()
    for synthesis, agreement in (("vista", 1.0), ("exact", 0.6)):
        ours = episodes[episodes["synthesis"] == synthesis]["return"].to_numpy()
        row = summary.loc[synthesis]
        assert row["episodes"] == 5 and row["terminal_agreement"] == pytest.approx(agreement)
        assert row["avlib_return"] == pytest.approx(ours.mean()) and row["vista_return"] == pytest.approx(real.mean())
        assert row["difference"] == pytest.approx((real - ours).mean())
        ci = stratified_bootstrap_ci(real - ours, statistic=lambda a: a.mean(axis=1), reps=5000, seed=0)
        assert (row["difference_low"], row["difference_high"]) == pytest.approx((ci.low, ci.high))
        assert row["difference_low"] <= row["difference"] <= row["difference_high"]
        steps = episodes[episodes["synthesis"] == synthesis]["steps"].mean()
        assert row["avlib_steps"] == pytest.approx(steps)


def test_an_interrupted_run_continues_to_the_same_file(trained: Path, tmp_path: Path, monkeypatch) -> None:
    whole = tmp_path / "whole"
    _stand_in(trained, whole, episodes=2)
    drive, calls = tr.drive, []

    def stop_after_four(*args, **kwargs):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append(1)
        return drive(*args, **kwargs)

    parts = tmp_path / "parts"
    monkeypatch.setattr(tr, "drive", stop_after_four)
    with pytest.raises(KeyboardInterrupt):
        _stand_in(trained, parts, episodes=2)
    assert len(_rows(parts / TRANSFER_FILES["episodes"])) == 4
    monkeypatch.setattr(tr, "drive", drive)
    _stand_in(trained, parts, episodes=2)
    assert (parts / TRANSFER_FILES["episodes"]).read_text() == (whole / TRANSFER_FILES["episodes"]).read_text()
    assert (parts / TRANSFER_FILES["summary"]).read_text() == (whole / TRANSFER_FILES["summary"]).read_text()
    more = [tr.Episode(3, c, "avlib") for c in tr.CONVENTIONS] + [tr.Episode(3, "-", "vista")]
    assert tr.missing(tr.EpisodeTable(parts / TRANSFER_FILES["episodes"]), tr.run_label(trained), 3, tr.CONVENTIONS) == more


def test_other_settings_are_refused(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    label = tr.run_label(trained)
    tr.transfer({label: trained}, {label: tr.checkpoint(trained)}, out, 1, ("vista",), real_env_id=VISTA_OBSTACLE)
    with pytest.raises(ValueError, match="other settings"):
        _stand_in(trained, out, episodes=1)
    with pytest.raises(ValueError, match="another checkpoint"):
        tr.transfer({label: trained}, {label: "0" * 16}, out, 1, ("vista",), real_env_id=VISTA_OBSTACLE)


def _one_line(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_bad_input_gives_one_line(trained: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    line = _one_line(["bench", "transfer", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")], capsys)
    assert line.startswith("avlib bench: error: ") and "nothing: no such run folder" in line
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "run.json").write_text(json.dumps({"status": "complete"}))
    line = _one_line(["bench", "transfer", str(unfinished), "--out", str(tmp_path / "o")], capsys)
    assert "no trained policy" in line
    line = _one_line(["bench", "transfer", str(trained), "--episodes", "0"], capsys)
    assert "--episodes must be >= 1" in line
    running = tmp_path / "running"
    running.mkdir()
    (running / "checkpoint.pt").write_bytes((trained / "checkpoint.pt").read_bytes())
    (running / "run.json").write_text(json.dumps({"status": "running"}))
    line = _one_line(["bench", "transfer", str(running), "--out", str(tmp_path / "o")], capsys)
    assert "its training is running, not complete" in line
    import avlib.envs.vista_real.compat as compat

    monkeypatch.setattr(compat, "available", lambda: (False, "vista is not installed; run `make vista`"))
    line = _one_line(["bench", "transfer", str(trained), "--out", str(tmp_path / "o")], capsys)
    assert "the real VISTA is not usable here" in line and "make vista" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not VISTA_OK, reason=f"real VISTA not usable here: {WHY_NOT}")
def test_real_vista_same_start_and_obstacle_then_transfer(trained: Path, tmp_path: Path, capsys) -> None:
    from avlib.envs.vista.dynamics import relative_state
    from avlib.rollout import load_policy
    from avlib.train.envs import make_env

    ours, _, spec = load_policy(trained)
    real = make_env("avlib/VistaRealLaneObstacle-v0", spec["env_kwargs"], spec["max_episode_steps"])
    try:
        for seed in (5, 6):
            _, a = ours.reset(seed=seed)
            _, b = real.reset(seed=seed)
            u, v = ours.unwrapped, real.unwrapped
            place = relative_state(u._obstacle.pose, u._path.pose(u._start))[:2]
            ado = v.task.world.agents[1].ego_dynamics.numpy()[:2]
            assert a["frame"] == b["frame"] and np.allclose(place, ado, atol=0.35), (place, ado)
    finally:
        ours.close()
        real.close()
    out = tmp_path / "real"
    assert cli.main(["bench", "transfer", str(trained), "--episodes", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "VISTA: return" in printed and "ETA" in printed and "steps/s" in printed
    rows = _rows(out / TRANSFER_FILES["episodes"])
    assert [r["simulator"] for r in rows] == ["avlib", "avlib", "vista"]
    assert all(float(r["lateral_abs_mean_m"]) >= 0.0 for r in rows)
    assert json.loads((out / TRANSFER_FILES["settings"]).read_text())["against"] == "avlib/VistaRealLaneObstacle-v0"


def _policies(gaps: dict[str, float], order_kept: bool) -> pd.DataFrame:
    """Episodes of several policies in both simulators: VISTA's return = avlib's + the policy's gap; the
    policies' avlib means increase with their name, their VISTA means too unless ``order_kept`` is false."""
    rows = []
    for i, (run, gap) in enumerate(gaps.items()):
        for k in range(1, 5):
            ours = 10.0 * (i + 1) + k
            theirs = ours + gap if order_kept else 100.0 - 10.0 * (i + 1) + k
            for synthesis, simulator, value in (("vista", "avlib", ours), ("-", "vista", theirs)):
                rows.append({"run": run, "seed": 0, "episode": k, "eval_seed": 100 + k, "synthesis": synthesis,
                             "simulator": simulator, "return": value, "steps": 10, "terminal": "out_of_lane",
                             "lateral_abs_mean_m": 0.5})
    return pd.DataFrame(rows, columns=tr.COLUMNS)


def test_pooled_difference_rank_and_agreement_by_hand() -> None:
    from avlib.analysis.transfer import pooled_transfer as pooled

    row = pooled(_policies({"a/ppo-cnn/trial0": 2.0, "a/ppo-cnn/trial1": 2.0, "a/a2c-cnn/trial0": 2.0}, True)).iloc[0]
    assert row["policies"] == 3 and row["episodes"] == 12 and row["terminal_agreement"] == 1.0
    assert (row["difference"], row["difference_low"], row["difference_high"]) == pytest.approx((2.0, 2.0, 2.0))
    assert row["policies_difference_contains_0"] == 0 and row["rank_correlation"] == pytest.approx(1.0)
    flipped = pooled(_policies({"a/x/trial0": 0.0, "a/x/trial1": 0.0, "a/y/trial0": 0.0}, False)).iloc[0]
    assert flipped["rank_correlation"] == pytest.approx(-1.0)


def test_the_paper_readme_says_what_the_transfer_means(tmp_path: Path) -> None:
    from avlib.analysis.readme import _transfer

    folder = tmp_path / "bench" / "transfer"
    assert "Not run yet" in "\n".join(_transfer(folder, tmp_path, 0.95))
    folder.mkdir(parents=True)
    _policies({"a/ppo-cnn/trial0": 1.0, "a/ppo-cnn/trial1": 1.0, "a/a2c-cnn/trial0": 1.0}, True).to_csv(
        folder / "episodes.csv", index=False)
    (tmp_path / "tables").mkdir()
    pd.DataFrame({"suite": ["vista", "vista", "racecar"], "config": ["ppo-cnn", "a2c-cnn", "a2c-resnet50"],
                  "kind": ["trained"] * 3, "iqm": [30.0, 50.0, 5.0]}).to_csv(tmp_path / "tables/final_iqm.csv",
                                                                         index=False)
    text = "\n".join(_transfer(folder, tmp_path, 0.95))
    assert "paired difference VISTA - avlib 1.0 (95% CI 1.0 to 1.0)" in text, text
    assert "span 20.0 here (30.0 to 50.0)" in text and "smaller than the differences between configurations" in text
    assert "rank in the same order" in text
    # A gap as large as the configurations' differences: the README says the comparisons may not carry over.
    _policies({"a/ppo-cnn/trial0": 25.0, "a/ppo-cnn/trial1": 25.0, "a/a2c-cnn/trial0": 25.0}, True).to_csv(
        folder / "episodes.csv", index=False)
    assert "could come out differently in the real VISTA" in "\n".join(_transfer(folder, tmp_path, 0.95))
    # Both conventions driven, the runs trained with one: the meaning is read from that one.
    both = _policies({"a/ppo-cnn/trial0": 1.0, "a/ppo-cnn/trial1": 1.0, "a/a2c-cnn/trial0": 1.0}, True)
    exact = both[both["simulator"] == "avlib"].assign(synthesis="exact")
    exact["return"] -= 30.0
    pd.concat([both, exact]).to_csv(folder / "episodes.csv", index=False)
    for run in ("a/ppo-cnn/trial0", "a/ppo-cnn/trial1", "a/a2c-cnn/trial0"):
        (tmp_path / run).mkdir(parents=True)
        (tmp_path / run / "run.json").write_text('{"spec": {"env_kwargs": {"synthesis": "vista"}}}')
    text = "\n".join(_transfer(folder, tmp_path, 0.95))
    assert "by at most about 1.0 (the pooled difference's CI under `vista`, the convention the runs trained with)" \
        in text, text


def test_a_finished_run_ships_its_policy_as_safetensors_and_drives_without_its_checkpoint(
        trained: Path, tmp_path: Path) -> None:
    """``policy.safetensors`` (data only, never pickle) holds the final policy and its spec: a copy of the run folder
    without ``checkpoint.pt`` (a fresh clone) drives the same episode, and ``bench transfer`` takes it."""
    import shutil

    from avlib.rollout import rollout

    shipped = trained / paths.RUN_WEIGHTS
    raw = shipped.read_bytes()
    size = int.from_bytes(raw[:8], "little")
    assert json.loads(raw[8:8 + size])["__metadata__"]["format"] == "avlib-policy-1" and len(raw) < 4 * 2**20
    clone = tmp_path / "clone-run"
    shutil.copytree(trained, clone, ignore=shutil.ignore_patterns("checkpoint.pt"))
    saved, paths.DATA = paths.DATA, trained.parent / "data"  # where the fixture's trace paths resolve
    try:
        here, there = rollout(trained, seed=7), rollout(clone, seed=7)
    finally:
        paths.DATA = saved
    assert (there.total_reward, there.steps, there.terminal) == (here.total_reward, here.steps, here.terminal)
    assert tr.checkpoint(clone) != tr.checkpoint(trained)  # the digest of the file it drives


def test_safetensors_files_read_back_and_a_damaged_one_is_one_line(tmp_path: Path) -> None:
    import torch

    from avlib.train import weights

    tensors = {"a": torch.arange(6, dtype=torch.float32).reshape(2, 3), "b": torch.ones(4, dtype=torch.bfloat16),
               "n": torch.tensor(3, dtype=torch.int64)}
    path = tmp_path / "p.safetensors"
    weights.write(path, tensors, {"format": "x"})
    metadata, back = weights.read(path)
    assert metadata == {"format": "x"} and set(back) == set(tensors)
    assert all(torch.equal(back[k], tensors[k]) and back[k].dtype == tensors[k].dtype for k in tensors)
    path.write_bytes(path.read_bytes()[:-3])
    with pytest.raises(ValueError, match=r"p.safetensors: is not a safetensors file of a policy \(tensor 'n'"):
        weights.read(path)


def test_a_run_without_a_policy_here_names_the_command_that_trains_it() -> None:
    from avlib.explore import no_policy_line

    line = no_policy_line(paths.ROOT / "data/runs/vista/ppo-cnn/trial0")
    assert "`make reproduce RESTART=vista/ppo-cnn/trial0` (avlib reproduce --restart vista/ppo-cnn/trial0)" in line
    assert "..." not in line
