"""Bad input gives one clear line, never a traceback or a silently wrong result (issue 12 §2, input part).

Broken traces are written straight from the format: a good tiny trace, then one file cut, zeroed or edited.
"""

from __future__ import annotations

import errno
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_errors import one_line_error
from vista_fixtures import frame_cache_dir, tiny_trace, write_tiny_trace  # noqa: F401

from avlib import cli

# --- helpers ---------------------------------------------------------------------------------------------------


def broken_copy(trace: Path, name: str) -> Path:
    copy = trace.parent / name
    shutil.copytree(trace, copy)
    return copy


def set_property(trace: Path, key: str, value: str) -> None:
    xml = trace / "params.xml"
    xml.write_text(re.sub(rf'name="{key}" value="[^"]*"', f'name="{key}" value="{value}"', xml.read_text()))


# --- traces check ----------------------------------------------------------------------------------------------


def test_traces_check_refuses_a_truncated_video(tiny_trace, capsys):  # noqa: F811
    bad = broken_copy(tiny_trace, "cut")
    video = bad / "camera_front.avi"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    line = one_line_error(["traces", "check", str(bad)], capsys)
    assert "camera_front.avi" in line and "frames decode" in line


def test_traces_check_refuses_a_corrupted_video(tiny_trace, capsys):  # noqa: F811
    bad = broken_copy(tiny_trace, "zeroed")
    video = bad / "camera_front.avi"
    data = bytearray(video.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 3000] = bytes(3000)  # two frames' JPEG data wiped; the file keeps its length
    video.write_bytes(bytes(data))
    line = one_line_error(["traces", "check", str(bad)], capsys)
    assert "camera_front.avi" in line and "truncated or corrupt" in line


@pytest.mark.parametrize(("file", "old", "new", "word"), [
    ("speed.csv", ",10.000000", ",1e300", "speed"),
    ("imu.csv", ",0.00000000,", ",55.0,", "yaw rate"),
])
def test_traces_check_refuses_impossible_motion(tiny_trace, capsys, file, old, new, word):  # noqa: F811
    bad = broken_copy(tiny_trace, f"bad_{word.replace(' ', '_')}")
    (bad / file).write_text((bad / file).read_text().replace(old, new, 1))
    line = one_line_error(["traces", "check", str(bad)], capsys)
    assert file in line and word in line and "data row 1" in line


@pytest.mark.parametrize(("key", "value", "words"), [
    ("fx", "1e308", "focal lengths"),
    ("fy", "0.001", "focal lengths"),
    ("cx", "-40", "principal point"),
    ("cy", "nan", "finite"),
    ("width", "1e400", "width='1e400'"),
    ("height", "100.5", "an integer"),
    ("position", "0,-1.7,0", "height"),
])
def test_traces_check_refuses_impossible_intrinsics(tiny_trace, capsys, key, value, words):  # noqa: F811
    bad = broken_copy(tiny_trace, f"bad_{key}")
    set_property(bad, key, value)
    line = one_line_error(["traces", "check", str(bad)], capsys)
    assert "params.xml" in line and words in line


def test_intrinsic_bounds_accept_the_rig_at_every_size():
    from avlib.envs.vista.camera import CameraParams

    for h, w in [(16, 16), (100, 160), (400, 640), (600, 960), (2000, 3200)]:
        CameraParams.rig(h, w).validate()


# --- leftovers of a killed recording ---------------------------------------------------------------------------


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_killed_synth_leftovers_are_ignored_and_swept(tiny_trace, tmp_path, monkeypatch, capsys):  # noqa: F811
    from avlib import paths
    from avlib.envs.vista.routes import find_traces

    root = tmp_path / "traces"
    shutil.copytree(tiny_trace, root / "synthetic" / "road")
    leftovers = [root / "synthetic" / f".road.{dead_pid()}.a1b2c3d4.tmp", root / "synthetic" / ".road.k3j4h5_x.tmp",
                 root / ".other.1.x.tmp"]
    for folder in leftovers:
        folder.mkdir(parents=True)
        (folder / "camera_front.avi").write_bytes(b"half a video")
    monkeypatch.setattr(paths, "TRACES", root)
    assert [p.name for p in find_traces()] == ["road"]
    assert cli.main(["traces", "check"]) == 0
    assert capsys.readouterr().out.count(": ok") == 1
    write_tiny_trace(root / "synthetic" / "road")  # the next recording of the same trace starts by sweeping
    assert not leftovers[0].exists() and not leftovers[1].exists()
    assert sorted(p.name for p in (root / "synthetic").iterdir()) == ["road"]


def test_a_live_recordings_temporary_folder_is_kept(tmp_path):
    from avlib.folders import sweep_temporaries

    live = tmp_path / f".road.{1}.abcd.tmp"  # pid 1 always runs
    live.mkdir()
    assert sweep_temporaries(tmp_path, "road") == [] and live.exists()


# --- unwritable output folders ----------------------------------------------------------------------------------


def refuse_writes(monkeypatch: pytest.MonkeyPatch, code: int = errno.EROFS) -> None:
    """Make every temporary file and folder fail as on a read-only file system (tests run as root: no chmod)."""
    import tempfile

    def refuse(*args, **kwargs):
        raise OSError(code, "Read-only file system" if code == errno.EROFS else "No space left on device")

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)


def test_traces_synth_into_a_read_only_folder(tmp_path, monkeypatch, capsys):
    refuse_writes(monkeypatch)
    line = one_line_error(["traces", "synth", str(tmp_path / "ro" / "t"), "--seconds", "0.2", "--size", "16x16"], capsys)
    assert f"make {tmp_path / 'ro'} writable" in line and "Read-only" in line


def test_frame_cache_in_a_read_only_folder(tiny_trace, frame_cache_dir, monkeypatch):  # noqa: F811
    from avlib.envs.vista.trace import Trace
    from avlib.io import OutputError

    trace = Trace.load(tiny_trace)
    refuse_writes(monkeypatch)
    with pytest.raises(OutputError, match=r"cannot write \(Read-only file system\); make .*cache/frames writable"):
        trace.frames()


# --- params.yaml ------------------------------------------------------------------------------------------------

BOMB = "".join(f"{a}: &{a} [{', '.join([f'*{p}'] * 9)}]\n" for p, a in zip("abcdefgh", "bcdefghi", strict=True))
BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + BOMB


def test_params_alias_bomb_is_refused_at_once(tmp_path, capsys):
    from avlib import config
    from avlib.schema import ParamsError

    path = tmp_path / "params.yaml"
    path.write_text(BOMB)
    start = time.perf_counter()
    line = one_line_error(["params", "check", str(path)], capsys)
    assert time.perf_counter() - start < 5.0
    assert "line 2: YAML alias *a is not allowed" in line
    with pytest.raises(ParamsError, match="alias"):
        config.load(path)


def test_params_duplicate_key_names_key_and_line(tmp_path, capsys):
    path = tmp_path / "params.yaml"
    path.write_text("protocol:\n  eval_episodes: 1\n  checkpoint_every: 5\n  eval_episodes: 3\n")
    line = one_line_error(["params", "check", str(path)], capsys)
    assert "line 4: key 'eval_episodes' is given twice (first on line 2)" in line


def test_params_huge_integer_is_one_line(tmp_path, capsys):
    path = tmp_path / "params.yaml"
    path.write_text("protocol:\n  eval_episodes: " + "9" * 400 + "\n")
    line = one_line_error(["params", "check", str(path)], capsys)
    assert "line 2" in line and "400 digits" in line


def test_params_messages_truncate_quoted_values(tmp_path, capsys):
    from avlib import config
    from avlib.schema import ParamsError

    path = tmp_path / "params.yaml"
    path.write_text("profile: " + "x" * 5000 + "\nprotocol:\n  trials: [" + ", ".join(["1"] * 3000) + "]\n")
    line = one_line_error(["params", "check", str(path)], capsys)
    assert "..." in line
    with pytest.raises(ParamsError) as err:
        config.parse({"protocol": {"eval_episodes": 10**5000}})
    assert len(str(err.value)) < 200 and "out of range" in str(err.value)


def test_repository_params_still_load():
    from avlib import config

    assert config.load().profile
    assert config.undocumented_differences(Path(config.paths.PARAMS).read_text()) == []


# --- stepping an ended episode ---------------------------------------------------------------------------------


class _Counter:
    """A minimal environment: ends (terminal "done") at its third step."""

    def __init__(self) -> None:
        self._steps = 0

    def reset(self) -> None:
        self._steps = 0

    def step(self, action):
        self._steps += 1
        ended = self._steps == 3
        return None, 1.0, ended, False, {"terminal": "done" if ended else None}


def test_ends_episodes_raises_after_the_end_until_reset():
    from avlib.envs.episode import ends_episodes

    env = type("Env", (_Counter,), {"step": ends_episodes(_Counter.step)})()
    assert [env.step(0)[2] for _ in range(3)] == [False, False, True]
    with pytest.raises(RuntimeError, match=r"^the episode has ended \(done\); call reset\(\)$"):
        env.step(0)
    env.reset()
    assert [env.step(0)[2] for _ in range(3)] == [False, False, True]


def test_racecar_step_after_the_time_limit_raises():
    from avlib.envs.racecar.env import RacecarLaneEnv

    env = RacecarLaneEnv(track="ring", image_size=16, max_episode_steps=2)
    try:
        env.reset(seed=0)
        assert env.step(np.zeros(1, np.float32))[3] is False
        assert env.step(np.zeros(1, np.float32))[3] is True
        with pytest.raises(RuntimeError, match=r"the episode has ended \(time_limit\); call reset\(\)"):
            env.step(np.zeros(1, np.float32))
        env.reset(seed=1)
        env.step(np.zeros(1, np.float32))
    finally:
        env.close()


# --- small structure checks (issue 12 §3) -----------------------------------------------------------------------


def test_one_psnr_and_no_readme_plots_import():
    from avlib.bench import fidelity
    from avlib.envs.vista_real import metrics

    assert fidelity.psnr is metrics.psnr
    readme = (Path(cli.__file__).parent / "analysis" / "readme.py").read_text()
    assert "avlib.plots" not in readme


def test_analyze_into_a_read_only_folder(tmp_path, monkeypatch, capsys):
    from synthetic_runs import write_synthetic_runs

    write_synthetic_runs(tmp_path / "runs", episodes=30, seeds=(0, 1), configs={("vista", "ppo-cnn"): (5e-5, 1.0, 2.0)})
    refuse_writes(monkeypatch)
    line = one_line_error(["analyze", str(tmp_path / "runs"), "--out", str(tmp_path / "ro"), "--reps", "100"], capsys)
    assert f"make {tmp_path / 'ro'} writable" in line and "Read-only" in line


def test_swap_in_is_all_or_nothing(tmp_path, monkeypatch):
    import os

    from avlib.folders import make_temporary, swap_in

    out = tmp_path / "out"
    (out / "tables").mkdir(parents=True)
    (out / "tables" / "old.csv").write_text("old")
    (out / "metrics.json").write_text("old")
    tmp = make_temporary(out, "analysis")
    (tmp / "tables").mkdir()
    (tmp / "metrics.json").write_text("new")
    calls, real = [], os.replace

    def third_fails(src, dst):
        calls.append(src)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(os, "replace", third_fails)
    with pytest.raises(OSError):
        swap_in(tmp, out, ("tables", "metrics.json"))
    monkeypatch.undo()
    assert (out / "tables" / "old.csv").read_text() == "old" and (out / "metrics.json").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "tables"]
