"""Returns and advantages as pure functions of a rollout (arrays shaped ``(T, N)``: steps x workers).

Episode ends are split as Gymnasium splits them: ``terminated`` (the task ended; the value after it is 0)
and ``truncated`` (a time limit or the end of a protocol episode cut it; the value after it is the
critic's estimate of the true next state). Bootstrapping on truncation but not on termination is what
VISTA's and Racecar-Gym's own loops get wrong (anchors §5).
"""

from __future__ import annotations

import numpy as np


def discounted_returns(rewards: np.ndarray, ends: np.ndarray, gamma: float) -> np.ndarray:
    """Monte-Carlo discounted returns ``G_t = r_t + gamma * G_{t+1}``, restarting after every episode end.

    REINFORCE's target (no critic, so nothing is bootstrapped: a cut episode's tail counts as zero).

    Args:
        rewards: ``(T, N)`` rewards.
        ends: ``(T, N)`` true where an episode ended at that step (terminated or truncated).
        gamma: discount factor.
    """
    out = np.zeros(rewards.shape, dtype=np.float64)
    running = np.zeros(rewards.shape[1:], dtype=np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running * (1.0 - ends[t])
        out[t] = running
    return out


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray, terminated: np.ndarray,
        ends: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalized advantage estimates (Schulman et al. 2016) and the critic's targets.

    ``delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)`` and
    ``A_t = delta_t + gamma * lam * (1 - end_t) * A_{t+1}``; ``lam = 1`` gives n-step returns (A2C),
    and a rollout's last row bootstraps from ``next_values`` unless it terminated.

    Args:
        rewards, values: ``(T, N)`` rewards and ``V(s_t)``.
        next_values: ``(T, N)`` ``V(s_{t+1})`` of the true next state (the final observation where an episode
            ended, not the reset one).
        terminated: ``(T, N)`` true where the task ended (no bootstrap).
        ends: ``(T, N)`` true where an episode ended for any reason (the advantage recursion restarts).
        gamma, lam: discount and GAE lambda.

    Returns:
        ``(advantages, returns)``, both ``(T, N)`` float64, ``returns = advantages + values``.
    """
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    adv = np.zeros(rewards.shape, dtype=np.float64)
    running = np.zeros(rewards.shape[1:], dtype=np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * lam * (1.0 - ends[t]) * running
        adv[t] = running
    return adv, adv + values


def td_targets(rewards: np.ndarray, next_values: np.ndarray, terminated: np.ndarray, gamma: float) -> np.ndarray:
    """One-step critic targets ``r_t + gamma * (1 - terminated_t) * V(s_{t+1})`` (arrays ``(T, N)``)."""
    return rewards + gamma * (1.0 - terminated) * next_values
