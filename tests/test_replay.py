"""The image replay buffer: each frame stored once, transitions read back exactly, overwritten frames never sampled,
and a buffer too large for the machine refused before training."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import torch
from test_train_resume import command, env, params_file

from avlib import config
from avlib.algos.replay_buffer import ReplayBuffer, memory_bytes


def _fill(buffer: ReplayBuffer, episodes: list[int], rng: np.random.Generator) -> dict[int, tuple]:
    """Store episodes of the given lengths (action = the transition's number); returns the naive record of each."""
    record, number = {}, 0
    for length in episodes:
        obs = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
        buffer.start(obs)
        for t in range(length):
            nxt = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
            terminated = t == length - 1 and length % 2 == 0
            buffer.add(np.array([number], np.float32), float(number) / 10, terminated, nxt)
            record[number] = (obs, nxt, float(number) / 10, terminated)
            obs, number = nxt, number + 1
    return record


def test_transitions_read_back_exactly_from_frames_stored_once() -> None:
    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(capacity=40, obs_shape=(4, 5, 3), action_dim=1)
    assert buffer.frames.shape == (40, 4, 5, 3)  # one frame per transition, no second copy for the next observation
    record = _fill(buffer, [7, 3, 12], rng)  # 22 transitions + 3 reset frames: nothing overwritten yet
    assert len(buffer) == 22
    torch.manual_seed(0)
    batch = buffer.sample(500, torch.device("cpu"))
    seen = set()
    for i in range(len(batch)):
        n = int(batch.actions[i, 0])
        obs, nxt, reward, terminated = record[n]
        assert np.array_equal(batch.obs[i].numpy(), obs) and np.array_equal(batch.next_obs[i].numpy(), nxt)
        assert batch.rewards[i].item() == pytest.approx(reward) and bool(batch.terminated[i]) == terminated
        seen.add(n)
    assert seen == set(record)


def test_after_wrapping_only_transitions_with_live_frames_are_sampled() -> None:
    rng = np.random.default_rng(1)
    buffer = ReplayBuffer(capacity=20, obs_shape=(4, 5, 3), action_dim=1)
    record = _fill(buffer, [9, 9, 9, 9], rng)  # 36 transitions, 40 frames (a reset frame per episode)
    # Frames 20..39 are live. Step t of episode e (transition 9e + t) starts at frame 10e + t: live for e >= 2, i.e.
    # transitions 18..35, although the transition ring still holds 16..35.
    assert len(buffer) == 18
    torch.manual_seed(0)
    batch = buffer.sample(400, torch.device("cpu"))
    assert {int(a) for a in batch.actions[:, 0]} == set(range(18, 36))
    for i in range(len(batch)):
        obs, nxt, _, _ = record[int(batch.actions[i, 0])]
        assert np.array_equal(batch.obs[i].numpy(), obs) and np.array_equal(batch.next_obs[i].numpy(), nxt)


def test_state_round_trip_continues_identically() -> None:
    rng = np.random.default_rng(2)
    a = ReplayBuffer(capacity=16, obs_shape=(4, 5, 3), action_dim=1)
    _fill(a, [6, 8, 5], rng)
    b = ReplayBuffer(capacity=16, obs_shape=(4, 5, 3), action_dim=1)
    b.load_state_dict(a.state_dict())
    torch.manual_seed(3)
    x = a.sample(64, torch.device("cpu"))
    torch.manual_seed(3)
    y = b.sample(64, torch.device("cpu"))
    assert all(torch.equal(getattr(x, k), getattr(y, k)) for k in ("obs", "actions", "rewards", "next_obs", "terminated"))
    with pytest.raises(ValueError, match="does not fit a buffer of 8 transitions"):
        ReplayBuffer(capacity=8, obs_shape=(4, 5, 3), action_dim=1).load_state_dict(a.state_dict())


def _resident_bytes() -> int:
    import os

    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_a_large_buffer_takes_memory_only_as_it_fills() -> None:
    before = _resident_bytes()
    buffer = ReplayBuffer(4000, (70, 310, 3), 1)  # 260 MB of frames
    assert buffer.frames.shape == (4000, 70, 310, 3) and not buffer.frames[-1].any()
    assert _resident_bytes() - before < 50e6
    buffer.start(np.full((70, 310, 3), 7, np.uint8))
    assert int(buffer.frames[0, 0, 0, 0]) == 7


def test_a_buffer_larger_than_the_memory_is_refused_in_one_line(tmp_path) -> None:
    params = params_file(tmp_path)
    data = config.load(params)
    data.algos.sac.buffer_size = 9_000_000  # 64x64x3 frames: 110 GB
    params.write_text(config.dump(data))
    assert memory_bytes(9_000_000, (64, 64, 3), 1) > 100e9
    out = subprocess.run(command(tmp_path / "run", params, algo="sac"), env=env(), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2, out.stderr[-2000:]
    line = out.stderr.strip().splitlines()[-1]
    assert "algos.sac.buffer_size 9000000" in line and "GiB available; lower buffer_size" in line
    assert "Traceback" not in out.stderr


def test_a_mark_gives_the_state_of_its_moment_after_later_steps_overwrote_it() -> None:
    rng = np.random.default_rng(4)
    buffer = ReplayBuffer(capacity=16, obs_shape=(4, 5, 3), action_dim=1)
    _fill(buffer, [7, 6], rng)
    then = buffer.state_dict()
    mark = buffer.mark()
    _fill(buffer, [9], rng)  # wraps: overwrites frames and transitions the mark's moment held
    assert buffer.frames_added > 16 and buffer.added > 16
    at_mark = buffer.state_dict(at_mark=mark)
    assert at_mark.keys() == then.keys()
    for key, value in then.items():
        assert torch.equal(at_mark[key], value) if isinstance(value, torch.Tensor) else at_mark[key] == value, key
    assert not torch.equal(buffer.state_dict()["frames"], then["frames"])
    buffer.mark()
    with pytest.raises(ValueError, match="not the latest"):
        buffer.state_dict(at_mark=mark)
