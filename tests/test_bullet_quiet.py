"""PyBullet's start-up lines stay out of stdout and stderr, while other output caught with them still shows."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300,
                          check=True)


def test_racecar_env_and_a_direct_client_print_nothing() -> None:
    result = _run("""
        import gymnasium as gym

        import avlib
        from avlib.envs.bullet import connect_direct

        env = gym.make("avlib/RacecarLane-v0", image_size=32)
        env.reset(seed=0)
        env.close()
        connect_direct()
        print("done")
    """)
    assert result.stdout == "done\n"
    assert "pybullet build time" not in result.stderr and "argv[0]=" not in result.stderr, result.stderr


def test_quiet_drops_only_the_chatter_and_restores_the_descriptors() -> None:
    result = _run("""
        import ctypes
        import os

        from avlib.envs.bullet import quiet

        libc = ctypes.CDLL(None)
        with quiet():
            libc.printf(b"pybullet build time: Jan 1 2025\\n")  # buffered by C stdio, as PyBullet's own line
            libc.printf(b"argv[0]=\\n")
            os.write(2, b"a real error\\n")
        print("after")
    """)
    assert result.stdout == "after\n"
    assert result.stderr == "a real error\n"
