"""What the console shows of a trial's log (:func:`avlib.runner.follow`)."""

from __future__ import annotations

import threading
from pathlib import Path

from avlib.estimate import Estimate
from avlib.plan import TrainingStage
from avlib.runner import follow


def test_a_stopped_kernels_zmq_error_is_not_shown_but_a_trainers_error_is(tmp_path: Path) -> None:
    log = tmp_path / "stage.log"
    log.write_text("ppo-cnn seed 0: episode 2/250, eval return 3.1\n"
                   "Traceback (most recent call last):\n"
                   "zmq.error.ZMQError: Socket operation on non-socket\n"
                   "ValueError: data/traces/synthetic/road1: no such trace\n")
    stage = TrainingStage("train_vista@exp2-0", [], tmp_path, "vista", "ppo-cnn", 0, "out of date", 250,
                          Estimate(None, "no measurement"))
    done, said = threading.Event(), []
    done.set()
    follow(stage, log, done, said.append)
    assert said == ["[train_vista@exp2-0] ppo-cnn seed 0: episode 2/250, eval return 3.1",
                    "[train_vista@exp2-0] ValueError: data/traces/synthetic/road1: no such trace"]
