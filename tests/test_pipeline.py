"""The real pipeline at smoke scale: real DVC, real papermill, real environments and training.

A temporary copy of the repository (its tracked and untracked-but-not-ignored files, without the committed
runs) becomes a fresh git repository; ``avlib reproduce --jobs 2`` (what ``make reproduce`` runs) executes every
stage with ``profile: smoke``, the training trials two at a time, and records them in ``dvc.lock``. The tests
then check that Table 1 and the three figures exist and agree with the run CSVs, that nothing is left out of
date, that each stage depends on exactly what it uses (a parameter, a module, another profile), and that a
training stage killed mid-run resumes to the CSV of an uninterrupted run.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pipeline_fixtures import BIN, KEEP_VENV
from pipeline_fixtures import sh as _sh
from scipy import stats

from avlib import paths
from avlib.config import dump as config_dump
from avlib.config import load as load_params

pytestmark = [pytest.mark.slow, pytest.mark.timeout(3600)]


def _trial_mean(root: Path, suite: str, config: str) -> pd.Series:
    frames = [pd.read_csv(csv) for csv in sorted((root / "data/runs" / suite / config).glob("trial*/episodes.csv"))]
    assert len(frames) == 2, f"smoke runs 2 trials of {config}"
    return pd.concat(frames).groupby("episode")["eval_return"].mean()


def test_table1_matches_the_run_csvs(repo: tuple[Path, dict[str, str]]) -> None:
    root, _ = repo
    table = pd.read_csv(root / "data/analysis/tables/table1.csv")
    configs = {suite: set(rows["config"]) for suite, rows in table.groupby("suite")}
    assert configs == {"vista": {"reinforce-cnn_authors", "a2c-cnn_authors", "ppo-cnn", "a2c-vit", "ppo-vit"},
                       "racecar": {"a2c-resnet50"},
                       "vista_well_posed": {"reinforce-cnn", "a2c-cnn", "ppo-cnn"}}
    for row in table.itertuples():
        curve = _trial_mean(root, row.suite, row.config)
        if np.ptp(curve.to_numpy()) == 0:
            assert np.isnan(row.pearson_r)
            continue
        r, p = stats.pearsonr(curve.index.to_numpy(), curve.to_numpy())
        assert row.pearson_r == pytest.approx(r, abs=1e-9) and row.p_value == pytest.approx(p, rel=1e-6)
    assert (root / "paper/tables/table1.md").read_text().count("|") > 10


def test_figures_videos_and_readme_exist(repo: tuple[Path, dict[str, str]]) -> None:
    root, _ = repo
    for name in ("figure1_left", "figure2", "figure3"):
        for ext in ("png", "pdf"):
            path = root / "paper/figures" / f"{name}.{ext}"
            assert path.stat().st_size > 1000, path
    videos = {p.stem for p in (root / "paper/videos").glob("*.mp4")}
    assert videos == {"vista-reinforce-cnn_authors", "vista-a2c-cnn_authors", "vista-ppo-cnn", "vista-a2c-vit",
                      "vista-ppo-vit",
                      "racecar-a2c-resnet50", "vista_well_posed-reinforce-cnn", "vista_well_posed-a2c-cnn",
                      "vista_well_posed-ppo-cnn"}, videos
    readme = (root / "paper/README.md").read_text()
    assert "figure2" in readme and "Table 1" in readme
    metrics = json.loads((root / "data/analysis/metrics.json").read_text())
    assert metrics


def _status(root: Path, env: dict[str, str]) -> set[str]:
    """The stages ``dvc status`` reports as changed."""
    return set(re.findall(r"^(\S+):\s*$", _sh([str(BIN / "dvc"), "status"], root, env), flags=re.M))


def _stages_changed_by(root: Path, env: dict[str, str], file: str, old: str, new: str) -> set[str]:
    """The stages ``dvc status`` reports after replacing ``old`` by ``new`` in ``file`` (restored afterwards)."""
    path = root / file
    original = path.read_text()
    assert old in original, (file, old)
    path.write_text(original.replace(old, new, 1))
    try:
        return _status(root, env)
    finally:
        path.write_text(original)


TRAINING = {f"train@exp{i}-{k}" for i in range(25) for k in range(4)}
"""Task vista: exp0-10 (Table 1 under the authors' protocol, well-posed, off-policy); vista_overtake: exp11-16
(skipped by smoke: 0 episodes); racecar: exp17-19 (exp18, exp19: off-policy, skipped); vista: exp20-24 (vista_text,
skipped by smoke)."""


def test_the_runner_trained_in_parallel_and_recorded_every_stage(repo: tuple[Path, dict[str, str]]) -> None:
    root, env = repo
    log = (root / "reproduce.log").read_text()
    assert "2 at once" in log and "training:" in log, log[:2000]  # the plan, with its estimate
    assert re.search(r"\[train@exp2-0\] ppo-cnn seed 0: episode 2/2, eval return -?\d", log), log[-3000:]
    assert log.count("recorded in dvc.lock") == len(TRAINING)
    assert _status(root, env) == set()
    # The run folders hold only committed results; the checkpoints live beside them.
    assert sorted(p.name for p in (root / "data/runs/vista/ppo-cnn/trial0").iterdir()) == \
        ["episodes.csv", "eval.mp4", "policy.safetensors", "run.json", "train.ipynb"]
    assert (root / "data/checkpoints/vista/ppo-cnn/trial0/checkpoint.pt").is_file()
    # A slot the profile leaves unused holds its marker only: the runner wrote it, no notebook ran for it.
    assert sorted(p.name for p in (root / "data/runs/vista_overtake/a2c-cnn/trial0").iterdir()) == ["skipped.json"]
    assert "[train@exp11-0] a slot this profile leaves unused" in log


def test_each_stage_depends_on_what_it_reads_and_nothing_else(repo: tuple[Path, dict[str, str]]) -> None:
    root, env = repo
    changed = _stages_changed_by(root, env, "params.yaml", "  reinforce:\n    gamma: 0.95", "  reinforce:\n    gamma: 0.9")
    assert changed == {f"train@exp{i}-{k}" for i in (0, 5, 20) for k in range(4)}
    # A setting every network reads (the compute precision) invalidates every training stage, and nothing upstream.
    assert _stages_changed_by(root, env, "params.yaml", "  precision: fp32", "  precision: bf16") == TRAINING
    # Another profile's budget, and the analysis code, leave every training stage up to date (the baselines and the
    # analysis read every suite's entry, so they may rerun: minutes).
    changed = _stages_changed_by(root, env, "params.yaml", "{paper: 250, quick: 6, smoke: 2}",
                                 "{paper: 250, quick: 7, smoke: 2}")
    assert changed <= {"baselines", "analysis", "paper"}, changed
    for module in ("avlib/analysis/stats.py", "avlib/analysis/summary.py", "avlib/plots.py"):
        changed = _stages_changed_by(root, env, module, '"""', '"""Edited. ')
        assert changed and not changed & TRAINING, (module, changed)
    # Another CPU records the hard trace with last-bit differences in a few frames: its bytes change, its recipe
    # does not, and the trained stages and the baselines stay up to date (only the trace stage's output differs).
    avi = root / "data/traces/synthetic" / load_params(root / "params.yaml").traces.hard_trace / "camera_front.avi"
    original = avi.read_bytes()
    avi.unlink()  # a new file: never write through into DVC's cache
    avi.write_bytes(original[:-1] + bytes([original[-1] ^ 1]))
    try:
        assert _status(root, env) == {"trace_prep"}
    finally:
        avi.unlink()
        avi.write_bytes(original)
    # Editing the PPO update invalidates exactly the PPO stages.
    ppo = {f"train@exp{i}-{k}" for i in (2, 4, 7, 12, 14, 22, 24) for k in range(4)}
    assert _stages_changed_by(root, env, "avlib/algos/ppo.py", '"""', '"""Edited. ') == ppo


TRAINING_CODE = """
import sys, tempfile
from pathlib import Path
import torch
from avlib import config
from avlib.stages import train as train_stage
from avlib.train import run_experiment
suite, algo, model = {suite!r}, {algo!r}, {model!r}
params = config.load(profile="smoke")
params.budget.max_episode_steps = 8  # imports are the question: a short episode runs every part
torch.set_num_threads(params.protocol.threads)  # as the stage: several of these share the cores
work = Path(tempfile.mkdtemp())
run_experiment(params, suite, config.Experiment(params.task_of(suite), suite, algo, model, 5e-5), 0, work / "run",
               episodes=1, progress=False, checkpoint_path=work / "checkpoint.pt")
train_stage.record_video(work / "checkpoint.pt", work / "eval.mp4", seed=9999)
"""
"""A training stage's work at the smallest scale: one short episode and its evaluation video."""
MODULES_USED = """
import json, sys
exec(compile(sys.argv[1], "<stage>", "exec"), {"__name__": "__stage__"})
files = {m.__file__ for n, m in sys.modules.items() if n.startswith("avlib") and getattr(m, "__file__", None)}
print(json.dumps(sorted(files)))
"""
"""Runs a stage's code (``argv[1]``) and prints the files of every avlib module it imported."""


def _notebook_code(notebook: Path, **parameters: object) -> str:
    """A stage notebook's code cells as one script, ``parameters`` set after its parameters cell (as papermill does)."""
    cells = json.loads(notebook.read_text())["cells"]
    parts = []
    for cell in cells:
        if cell["cell_type"] != "code":
            continue
        parts.append("".join(cell["source"]))
        if "parameters" in cell.get("metadata", {}).get("tags", []):
            parts += [f"{name} = {value!r}" for name, value in parameters.items()]
    return "\n".join(parts) + "\n"


def _stage_cases(root: Path, work: Path) -> dict[str, str]:
    """The code each checked stage runs, at small scale, writing under ``work``: every stage but the training ones
    (one per task and network family of those)."""
    params = load_params(root / "params.yaml", profile="smoke")
    params.traces.size = (32, 48)  # four 1 s traces at 32x48: the recorder's code, in seconds
    params.profiles["smoke"].trace_seconds = 1.0
    tiny = work / "tiny-traces.yaml"
    tiny.write_text(config_dump(params))
    return {
        "trace_prep": _notebook_code(root / "notebooks/00_trace_prep.ipynb", params_file=str(tiny),
                                     out_dir=str(work / "traces")),
        "baselines": f"from avlib import cli\ncli.main(['baselines', '--out', {str(work / 'baselines')!r}, '--episodes', "
                     "'1', '--profile', 'smoke'])\n",
        "analysis": _notebook_code(root / "notebooks/30_analysis.ipynb", out_dir=str(work / "analysis")),
        "paper": _notebook_code(root / "notebooks/40_paper.ipynb", out_dir=str(work / "paper")),
        **{stage: TRAINING_CODE.format(suite=suite, algo=algo, model=model) for stage, suite, algo, model in TRAINING_CASES},
    }


TRAINING_CASES = [("train@exp2-0", "vista", "ppo", "cnn"), ("train@exp3-0", "vista", "a2c", "vit"),
                  ("train@exp5-0", "vista_well_posed", "reinforce", "cnn"), ("train@exp17-0", "racecar", "a2c", "resnet50")]
CHECKED_STAGES = ["trace_prep", "baselines", "analysis", "paper", *(case[0] for case in TRAINING_CASES)]


@pytest.fixture(scope="module")
def used_modules(repo: tuple[Path, dict[str, str]], tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple]:
    """``(exit status, stdout, stderr)`` of :data:`MODULES_USED` for each checked stage, two at a time (the machine's
    cores): one after another the training ones took most of 20 minutes."""
    root, env = repo
    work = tmp_path_factory.mktemp("used-modules")
    cases = _stage_cases(root, work)
    results: dict[str, tuple] = {}
    pending = list(cases)
    running: dict[str, tuple] = {}
    deadline = time.monotonic() + 1500
    while pending or running:
        while pending and len(running) < 2:
            stage = pending.pop(0)
            out, err = (open(work / f"{stage}.{ext}", "w+") for ext in ("out", "err"))
            running[stage] = (subprocess.Popen([sys.executable, "-c", MODULES_USED, cases[stage]], cwd=root, env=env,
                                               stdout=out, stderr=err, text=True), out, err)
        for stage, (proc, out, err) in list(running.items()):
            if proc.poll() is None and time.monotonic() < deadline:
                continue
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            with out, err:
                out.seek(0)
                err.seek(0)
                results[stage] = (proc.returncode if time.monotonic() < deadline else "killed: past 1500 s", out.read(),
                                  err.read())
            del running[stage]
        time.sleep(0.2)
    return results


@pytest.mark.parametrize("stage", CHECKED_STAGES)
def test_each_stage_declares_every_module_it_runs(repo: tuple[Path, dict[str, str]], used_modules: dict[str, tuple],
                                                  stage: str) -> None:
    """The modules a stage really imports (for training: the run, its evaluation and its video) all lie in the stage's
    deps, so no edit that changes a result can leave the stage up to date."""
    from dvc.repo import Repo

    root, _ = repo
    code, stdout, stderr = used_modules[stage]
    assert code == 0, stderr[-3000:]
    # Run from the copy, the interpreter imports the copy's avlib (the working directory comes first on sys.path).
    used = {Path(f).resolve().relative_to(root.resolve()).as_posix() for f in json.loads(stdout.splitlines()[-1])}
    with Repo(str(root)) as dvc_repo:
        deps = [d.def_path for s in dvc_repo.index.stages if s.name == stage for d in s.deps]
    assert deps
    missing = sorted(m for m in used if not any(m == d or m.startswith(d.rstrip("/") + "/") for d in deps))
    assert not missing, f"{stage} uses modules it does not depend on: {missing}"


def _episodes(root: Path, run: str) -> pd.DataFrame:
    return pd.read_csv(root / "data/runs" / run / "episodes.csv").drop(columns=["wall_s", "train_s", "eval_s"])


def test_a_killed_training_stage_resumes_to_the_uninterrupted_csv(repo: tuple[Path, dict[str, str]]) -> None:
    """SIGKILL mid-run, then ``dvc repro``: the stage continues from its checkpoint and ends with the CSV of an
    uninterrupted run; a checkpoint from other settings is never resumed (the stage starts over and says why).
    Runs last: it changes the copy's parameters (restored afterwards)."""
    root, env = repo
    stage, run = "train@exp5-0", "vista_well_posed/reinforce-cnn/trial0"
    ckpt = root / "data/checkpoints" / run / "checkpoint.pt"
    params = root / "params.yaml"
    original = params.read_text()
    longer = original.replace("{paper: 100, quick: 6, smoke: 2}", "{paper: 100, quick: 6, smoke: 6}", 1).replace(
        "  checkpoint_every: 10\n", "  checkpoint_every: 2\n")
    assert longer.count("smoke: 6}") == 1  # the vista_well_posed suite's smoke budget
    params.write_text(longer)
    repro = [str(BIN / "dvc"), "repro", "--single-item", stage]
    try:
        ckpt.unlink()
        _sh(repro, root, env)
        uninterrupted = _episodes(root, run)
        assert len(uninterrupted) == 6
        ckpt.unlink()
        proc = subprocess.Popen([*repro, "--force"], cwd=root, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        meta = root / "data/runs" / run / "run.json"
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            with contextlib.suppress(OSError, ValueError):
                if json.loads(meta.read_text())["episodes_done"] in (2, 4):
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the stage ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        killed_at = json.loads(meta.read_text())["episodes_done"]
        out = _sh(repro, root, env)
        assert f"at episode {killed_at} of 6" in out, out[-2000:]
        pd.testing.assert_frame_equal(_episodes(root, run), uninterrupted)
        # Other settings (here the checkpoint interval, part of the run's protocol): the stage starts over.
        params.write_text(longer.replace("  checkpoint_every: 2\n", "  checkpoint_every: 3\n"))
        out = _sh(repro, root, env)
        assert "different settings (protocol)" in out and "from the start" in out, out[-2000:]
        pd.testing.assert_frame_equal(_episodes(root, run), uninterrupted)
    finally:
        params.write_text(original)


@contextlib.contextmanager
def _edited(root: Path, texts: dict[str, str], made: tuple[str, ...]) -> Iterator[None]:
    """The copy's files ``texts`` (path -> new text, a new file or a changed one) for the block; afterwards the
    files, ``dvc.lock`` and ``data/analysis`` as they were, and the folders ``made`` removed."""
    import shutil

    before = {name: (root / name).read_text() if (root / name).exists() else None for name in texts}
    lock = (root / "dvc.lock").read_bytes()
    keep = root.parent / "kept-analysis"
    shutil.rmtree(keep, ignore_errors=True)
    shutil.copytree(root / "data/analysis", keep)
    for name, text in texts.items():
        (root / name).write_text(text)
    try:
        yield
    finally:
        for name, text in before.items():
            if text is None:
                (root / name).unlink()
            else:
                (root / name).write_text(text)
        (root / "dvc.lock").write_bytes(lock)
        shutil.rmtree(root / "data/analysis")
        shutil.copytree(keep, root / "data/analysis")
        for folder in made:
            shutil.rmtree(root / folder, ignore_errors=True)


def _params_with(root: Path, **entries: str) -> str:
    """The copy's ``params.yaml`` text with each of ``entries`` (section name -> YAML lines) first in its section."""
    text = (root / "params.yaml").read_text()
    for section, lines in entries.items():
        assert f"\n{section}:\n" in text, section
        text = text.replace(f"\n{section}:\n", f"\n{section}:\n{lines}", 1)
    return text


def test_a_suite_added_in_params_alone_trains_and_is_analysed(repo: tuple[Path, dict[str, str]]) -> None:
    """Suites are data: a suite and one configuration added to ``params.yaml`` (nothing else) become training stages
    that train with the suite's overrides and budget, and a row of the analysis. The copy is restored afterwards."""
    root, env = repo
    added = _params_with(root, suites="  vista_near:\n    episodes: {paper: 5, quick: 3, smoke: 3}\n"
                         "    convergence_bar: 50.0\n    overrides: {env: {obstacle_distance_m: [30.0, 35.0]}}\n",
                         experiments="  - {task: vista, suite: vista_near, algo: reinforce, model: cnn, lr: 1.0e-4}\n")
    assert added.count("vista_near") == 2
    with _edited(root, {"params.yaml": added}, ("data/runs/vista_near", "data/checkpoints/vista_near")):
        assert {f"train@exp0-{k}" for k in range(4)} <= _status(root, env)  # the list's first entry now
        _sh([str(BIN / "avlib"), "reproduce", "--jobs", "2", "--only", "vista_near/*"], root, env, timeout=1200)
        for trial in (0, 1):
            run = root / "data/runs/vista_near/reinforce-cnn" / f"trial{trial}"
            meta = json.loads((run / "run.json").read_text())
            assert meta["spec"]["env_kwargs"]["obstacle_distance_m"] == [30.0, 35.0] and meta["spec"]["lr"] == 1e-4
            assert len(pd.read_csv(run / "episodes.csv")) == 3
        _sh([str(BIN / "dvc"), "repro", "--single-item", "analysis"], root, env, timeout=1200)
        table = pd.read_csv(root / "data/analysis/tables/table1.csv")
        row = table[table.suite == "vista_near"]
        assert list(row.config) == ["reinforce-cnn"] and int(row.trials.iloc[0]) == 2

TOY_MODULE = '''"""A toy task: keep a drifting car in its lane, seen as a 64x64 image (the toy test's one module)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np


@dataclass
class ToyConfig:
    """The toy task's settings (params.yaml: envs.toy)."""

    id: str = "avlib/ToyLane-v0"
    max_episode_steps: int = 12
    drift: float = 0.08


class ToyLaneEnv(gymnasium.Env):
    """Lane keeping from pixels: the action steers, the reward is the lane term, leaving the lane ends it."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, max_episode_steps: int = 12, drift: float = 0.08, render_mode: str | None = None) -> None:
        self.drift, self.render_mode = drift, render_mode
        self.observation_space = gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.x, self.t, self.limit = 0.0, 0, max_episode_steps

    def _obs(self) -> np.ndarray:
        img = np.zeros((64, 64, 3), np.uint8)
        img[:, int(np.clip(32 - 16 * self.x, 0, 63)), 0] = 255
        return img

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-0.3, 0.3)), 0
        return self._obs(), {"terminal": None, "completion": 0.0}

    def step(self, action):
        self.x += 0.1 * float(np.clip(action[0], -1, 1)) + float(self.np_random.normal(0, self.drift))
        self.t += 1
        out = abs(self.x) > 1.0
        return self._obs(), 0.0 if out else 1.0 - self.x**2, out, False, {
            "terminal": "out_of_lane" if out else None, "completion": self.t / self.limit}

    def render(self):
        return self._obs()


class Centre:
    """The toy task's scripted driver: steer back to the lane centre."""

    def reset(self, env) -> None:
        """Nothing to forget."""

    def __call__(self, env) -> np.ndarray:
        return np.array([float(np.clip(-3.0 * env.unwrapped.x, -1, 1))], np.float32)
'''
TOY_ENTRY = '''
from avlib.envs.toy import ToyConfig  # noqa: E402

register(Task(name="toy", title="Toy lane", settings=ToyConfig,
              environments={"avlib/ToyLane-v0": Environment("avlib.envs.toy:ToyLaneEnv", 12)},
              drivers={"scripted": "avlib.envs.toy:Centre"}, assumed_steps=12))
'''


def test_a_task_added_through_the_registry_and_params_trains_and_is_analysed(repo: tuple[Path, dict[str, str]]) -> None:
    """A new task is one module, one registry entry and its params.yaml entries (ARCHITECTURE.md): nothing in
    dvc.yaml or elsewhere. It trains through the real pipeline, its baselines drive, and the analysis gives it a
    Table 1 row under its suite's title. The copy is restored afterwards."""
    root, env = repo
    added = _params_with(root, suites="  toy:\n    title: Toy lane\n    episodes: {paper: 5, quick: 3, smoke: 3}\n"
                         "    convergence_bar: 5.0\n    overrides: {}\n",
                         envs="  toy:\n    id: avlib/ToyLane-v0\n    max_episode_steps: 12\n    drift: 0.08\n",
                         experiments="  - {task: toy, suite: toy, algo: ppo, model: cnn, lr: 1.0e-4}\n")
    assert added.count("toy") == 4  # suite, envs entry, task and suite of the configuration
    registry = (root / "avlib/envs/tasks.py").read_text() + TOY_ENTRY
    edits = {"avlib/envs/toy.py": TOY_MODULE, "avlib/envs/tasks.py": registry, "params.yaml": added}
    env = dict(env, PYTHONPATH=str(root))  # the copy's avlib, with its new task, in every command and kernel
    with _edited(root, edits, ("data/runs/toy", "data/checkpoints/toy")):
        out = _sh([str(BIN / "avlib"), "reproduce", "--jobs", "2", "--only", "toy/*"], root, env, timeout=1200)
        assert "[train@exp0-0]" in out, out[-3000:]
        for trial in (0, 1):
            meta = json.loads((root / "data/runs/toy/ppo-cnn" / f"trial{trial}" / "run.json").read_text())
            assert (meta["spec"]["task"], meta["spec"]["env_id"], meta["status"]) == ("toy", "avlib/ToyLane-v0", "complete")
            assert meta["spec"]["env_kwargs"] == {"max_episode_steps": 12, "drift": 0.08}
        baselines = root.parent / "toy-baselines"
        _sh([str(BIN / "avlib"), "baselines", "--out", str(baselines), "--episodes", "1", "--only", "toy"], root, env)
        assert set(pd.read_csv(baselines / "toy.csv")["baseline"]) == {"zero", "scripted"}
        _sh([str(BIN / "dvc"), "repro", "--single-item", "analysis"], root, env, timeout=1200)
        table = pd.read_csv(root / "data/analysis/tables/table1.csv")
        row = table[table.suite == "toy"]
        assert list(row.config) == ["ppo-cnn"] and int(row.trials.iloc[0]) == 2
        assert "| Toy lane | PPO | CNN |" in (root / "data/analysis/tables/table1.md").read_text()


def test_a_fresh_clone_rebuilds_the_paper_from_the_committed_runs(clone: tuple[Path, dict[str, str]]) -> None:
    """``make paper`` on a fresh clone trains nothing and rebuilds the analysis and ``paper/`` from the runs in git;
    run again, it changes no file."""
    root, env = clone
    if not any((root / "data/runs").glob("*/*/trial*/episodes.csv")):
        pytest.skip("no runs are committed yet")
    before = {p: p.read_bytes() for p in (root / "data/runs").rglob("*") if p.is_file()}
    out = _sh(["make", *KEEP_VENV, "paper"], root, env, timeout=1200)
    assert {p: p.read_bytes() for p in (root / "data/runs").rglob("*") if p.is_file()} == before
    readme = (root / "paper/README.md").read_text()
    assert "Claims of the paper" in readme and "Table 1" in readme
    table = pd.read_csv(root / "data/analysis/tables/table1.csv")
    assert {"pearson_r", "paper_pc"} <= set(table.columns)
    # The console shows a summary of each notebook, not its tables; a rebuild with nothing changed writes the same
    # bytes (the executed notebooks hold no timings), so dvc.lock and every output stay as they are.
    assert "data/notebooks/30_analysis.ipynb: ran " in out and "pearson_r" not in out, out[-3000:]
    built = [root / "dvc.lock", *(p for name in ("data/notebooks", "data/analysis", "paper")
                                  for p in sorted((root / name).rglob("*")) if p.is_file())]
    first = {p: p.read_bytes() for p in built}
    _sh([str(BIN / "dvc"), "repro", "--force", "--single-item", "analysis", "paper"], root, env, timeout=1200)
    assert [p for p in built if p.read_bytes() != first[p]] == []


def test_the_shared_venv_still_installs_avlib_from_this_checkout(clone: tuple[Path, dict[str, str]]) -> None:
    """The clone's make commands ran with its .venv being this one: they must not have reinstalled avlib there."""
    found = subprocess.run([sys.executable, "-c", "import avlib; print(avlib.__file__)"], cwd="/", capture_output=True,
                           text=True, check=True).stdout.strip()
    assert Path(found).resolve().is_relative_to(paths.ROOT.resolve()), found
