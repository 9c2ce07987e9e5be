"""``avlib bench readings``: what each reading of the paper does before any learning happens.

For every setting (a reading of the paper where it is silent or ambiguous, as ``params.yaml: envs.vista``
overrides; one of them is the authors' scripts' environment, :data:`AUTHORS_SUITE`'s) it drives, on the same evaluation
seeds: an untrained policy (the network at its initialization, at ``models.init_sigma`` and at the alternative
sigma, and with the authors' head, sampling its Gaussian as training does: the on-policy start and the off-policy
``warmup: policy``), uniform actions over the box (``warmup: uniform``, SB3's), the zero action, the scripted lane
follower and the scripted avoider (:mod:`avlib.baselines`). It reports the median episode length, the mean return,
the mean discounted return (gamma of PPO) and the terminal-cause shares (``readings.md``/``.json``), and every
episode's return, length and terminal cause (``readings_episodes.csv``): whether an untrained agent can learn at
all, and whether the reward ranks driving past the obstacle above crashing into it.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

from avlib import baselines, config
from avlib.io import write_text
from avlib.models import ModelsConfig, create_policy

AUTHORS_SUITE = "vista"
"""The suite whose environment overrides are the authors' scripts' environment (DRIVE-Sim 19f694e ``vista_nautilus/``;
``params.yaml: suites.vista.overrides.env``): eq. 5's overlap over the buffered box, each step floored at 0, one fixed
start (``world.set_seed(47)`` before every reset), VISTA's heading bound and no step cap."""

SETTINGS: dict[str, dict[str, Any]] = {
    "params.yaml (paper reward, steering-wheel limit, controller box)": {},
    "action box = steering limit": {"action_box": "steering_limit"},
    "heading limit (VISTA's lane task)": {"rotation_limit": "heading"},
    "well-posed reward": {"reward": "well_posed"},
    "exact synthesis": {"synthesis": "exact"},
    "authors' scripts (buffered denominator, floor 0, fixed start, heading limit, no cap)": None,
}
"""The readings compared: name -> overrides of ``params.yaml: envs.vista`` (``None``: those of the suite
:data:`AUTHORS_SUITE`, read from ``params.yaml``)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench readings``."""
    parser.add_argument("--trace", action="append", required=True, metavar="DIR", help="VISTA trace folder")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per policy and setting (default 20)")
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.03, 0.1],
                        help="initial sigmas of the untrained policy, in units of the action half-range")
    parser.add_argument("--setting", action="append", metavar="TEXT",
                        help="only the settings whose name contains TEXT (repeatable; default all), e.g. authors")
    parser.add_argument("--name", default="readings", help="stem of the output files (default readings)")
    parser.add_argument("--out", type=Path, default=Path("bench/readings"),
                        help="folder for <name>.md/.json and <name>_episodes.csv")


class UntrainedPolicy:
    """An untrained CNN policy sampling its Gaussian, as the training collector does at episode 1.

    Args:
        models: the head settings (``ModelsConfig``: ``init_sigma``, or ``head: authors``).
        algo: the algorithm it stands for (the authors' head gives REINFORCE its own sigma).
    """

    def __init__(self, models: Any, env: Any, seed: int, algo: str | None = None) -> None:
        import torch

        from avlib.train.envs import ActionScaler

        torch.manual_seed(seed)
        self.policy = create_policy("cnn", env.observation_space, env.action_space, models, algo=algo).eval()
        self.scaler = ActionScaler(env.action_space)
        self.generator = torch.Generator().manual_seed(seed)

    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""

    def __call__(self, env: Any, obs: Any) -> Any:
        import numpy as np
        import torch

        with torch.no_grad():
            mu, sigma, _ = self.policy(torch.from_numpy(np.ascontiguousarray(obs)[None]))
            action = mu + sigma * torch.randn(mu.shape, generator=self.generator)
        return self.scaler(action.numpy()[0])


class UniformPolicy:
    """Uniform draws over the action box: Stable-Baselines3's warm-up for SAC and TD3 (``algos.*.warmup: uniform``)."""

    def __init__(self, env: Any, seed: int) -> None:
        import numpy as np

        self.low, self.high = env.action_space.low, env.action_space.high
        self.rng = np.random.default_rng(seed)

    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""

    def __call__(self, env: Any, obs: Any) -> Any:
        return self.rng.uniform(self.low, self.high).astype(self.low.dtype)


class Scripted:
    """A baseline of :mod:`avlib.baselines` behind the ``(env, obs) -> action`` call of this benchmark."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def reset(self, env: Any) -> None:
        self.policy.reset(env)

    def __call__(self, env: Any, obs: Any) -> Any:
        return self.policy(env)


def _episode(env: Any, policy: Any, seed: int, gamma: float) -> dict[str, Any]:
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    total = disc = 0.0
    steps, scale = 0, 1.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env, obs))
        total += float(reward)
        disc += scale * float(reward)
        scale *= gamma
        steps += 1
        if terminated or truncated:
            return {"return": total, "discounted": disc, "steps": steps,
                    "terminal": info.get("terminal") or ("time_limit" if truncated else "done")}


def selected_settings(texts: list[str] | None) -> dict[str, dict[str, Any]]:
    """The :data:`SETTINGS` whose name contains one of ``texts`` (all of them for None); none matching is an error."""
    if not texts:
        return dict(SETTINGS)
    chosen = {name: o for name, o in SETTINGS.items() if any(t.lower() in name.lower() for t in texts)}
    if not chosen:
        raise ValueError(f"--setting {' '.join(texts)}: matches no setting; choose from: {'; '.join(SETTINGS)}")
    return chosen


def _policies(env: Any, env_id: str, sigmas: list[float]) -> list[tuple[str, Any]]:
    """The drivers of every setting: untrained (avlib's head at each sigma, the authors' head), uniform, scripted."""

    policies = [(f"untrained (sigma {sigma:g})", UntrainedPolicy(ModelsConfig(init_sigma=sigma), env, 0))
                for sigma in sigmas]
    authors = ModelsConfig(head="authors")
    policies.append(("untrained, authors' head (sigma 0.055 1/m: PPO, A2C)", UntrainedPolicy(authors, env, 0)))
    policies.append(("untrained, authors' head (sigma 0.010 1/m: REINFORCE)",
                     UntrainedPolicy(authors, env, 0, algo="reinforce")))
    policies.append(("uniform over the box (SB3's off-policy warm-up)", UniformPolicy(env, 0)))
    return policies + [(name, Scripted(baselines.policy_for(name, "vista"))) for name in ("zero", "scripted", "avoider")]


def measure(traces: list[str], episodes: int, sigmas: list[float],
            settings: dict[str, dict[str, Any] | None] | None = None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(summary, episodes)``: one summary row per (setting, policy) (median steps, mean return and discounted
    return, terminal shares) and one row per episode (seed, return, discounted return, steps, terminal cause).

    Each setting is ``params.yaml``'s VISTA task (``envs.vista``) with the setting's overrides; the time limit is
    the task's own (no profile cap; none at all under ``max_episode_steps: null``)."""
    import numpy as np

    from avlib.train.envs import env_kwargs, make_env

    params = config.load()
    gamma = params.algos.ppo.gamma
    env_id = "avlib/VistaLaneObstacle-v0"
    seeds = [10_000 + i for i in range(episodes)]
    rows, per_episode = [], []
    for setting, overrides in (SETTINGS if settings is None else settings).items():
        if overrides is None:
            overrides = params.suites[AUTHORS_SUITE].overrides.env
        env = make_env(env_id, {**env_kwargs("vista", "cnn", params, traces), **overrides}, None)
        try:
            for name, policy in _policies(env, env_id, sigmas):
                results = [_episode(env, policy, s, gamma) for s in seeds]
                per_episode += [{"setting": setting, "policy": name, "seed": s, **r}
                                for s, r in zip(seeds, results, strict=True)]
                causes = Counter(r["terminal"] for r in results)
                rows.append({"setting": setting, "policy": name, "episodes": episodes,
                             "median_steps": float(np.median([r["steps"] for r in results])),
                             "mean_return": float(np.mean([r["return"] for r in results])),
                             "mean_discounted_return": float(np.mean([r["discounted"] for r in results])),
                             **{f"share_{c}": causes[c] / episodes for c in sorted(causes)}})
        finally:
            env.close()
    return rows, per_episode


def episodes_csv(rows: list[dict[str, Any]]) -> str:
    """The per-episode rows as CSV text."""
    import csv
    import io

    out = io.StringIO()
    writer = csv.DictWriter(out, ["setting", "policy", "seed", "return", "discounted", "steps", "terminal"],
                            lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    causes = sorted({k for r in rows for k in r if k.startswith("share_")})
    head = ["setting", "policy", "median steps", "mean return", "mean discounted return"] + [
        c.removeprefix("share_").replace("_", " ") for c in causes]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        cells = [r["setting"], r["policy"], f"{r['median_steps']:.0f}", f"{r['mean_return']:.1f}",
                 f"{r['mean_discounted_return']:.1f}"] + [f"{r.get(c, 0.0):.2f}" for c in causes]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Measure the chosen settings and write ``<name>.{json,md}`` and ``<name>_episodes.csv`` into ``--out``."""
    import torch

    try:
        settings = selected_settings(args.setting)
    except ValueError as exc:
        print(f"avlib bench readings: {exc}")
        return 2
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", args.name) or args.name.startswith("."):
        print(f"avlib bench readings: --name {args.name!r} must be a plain file stem (letters, digits, _ . -)")
        return 2
    torch.set_num_threads(1)
    rows, per_episode = measure(args.trace, args.episodes, args.sigmas, settings)
    write_text(args.out / f"{args.name}.json", json.dumps(rows, indent=2) + "\n")
    write_text(args.out / f"{args.name}.md", markdown(rows))
    write_text(args.out / f"{args.name}_episodes.csv", episodes_csv(per_episode))
    print(markdown(rows))
    return 0
