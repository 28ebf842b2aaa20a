"""The evaluation protocol (docs/PROTOCOL.md) from Python: the fixed episode lists
``learner eval`` runs, and ``evaluate``, which runs a Python policy on them exactly
as ``learner eval`` runs a trained network, so that its numbers stand beside
RESULTS.md's."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _native

#: The settings ``learner eval`` reports, in its order: the paper's four from the
#: training starts, then the same from any start (L >= 1).
SETTINGS = (
    "seen-known",
    "seen-novel",
    "unseen-known",
    "unseen-novel",
    "seen-known-any-start",
    "seen-novel-any-start",
    "unseen-known-any-start",
    "unseen-novel-any-start",
)


class EvalEpisode(NamedTuple):
    """One episode of a setting's list."""

    scene_index: int
    target: str
    x: int
    y: int
    #: 0 = north, clockwise in 45° steps.
    heading: int


def eval_episodes(
    room: str,
    setting: str,
    *,
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = _native.DEFAULT_WORLD_SEED,
    episodes: int = _native.DEFAULT_EPISODES,
    eval_seed: int = _native.DEFAULT_EVAL_SEED,
    scenes: Optional[str] = None,
) -> list[EvalEpisode]:
    """The fixed episode list of (``room``, ``setting``): ``episodes`` per scene,
    drawn from ``eval_seed`` as ``learner eval --episodes N --eval-seed S`` draws
    them (the seen settings run in training scenes 1, 5, 9, 13 and 17, the unseen
    ones in 26-30; ``validation-known`` in 21-25)."""
    return [
        EvalEpisode(*e)
        for e in _native.eval_episodes(
            room, setting, world, world_file, world_seed, episodes, eval_seed, scenes
        )
    ]


class UniformPolicy:
    """The random baseline: equal logits over the action set, so ``evaluate``
    samples uniformly with each episode's action RNG, as ``learner eval-random``."""

    def __init__(self, num_actions: int) -> None:
        self.num_actions = num_actions

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.zeros((obs["target"].shape[0], self.num_actions), dtype=np.float32)


Policy = Callable[..., Any]


def evaluate(
    policy: Union[Policy, str],
    room: str = "kitchen",
    *,
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = _native.DEFAULT_WORLD_SEED,
    stop: bool = False,
    settings: Optional[Sequence[str]] = None,
    episodes: int = _native.DEFAULT_EPISODES,
    eval_seed: int = _native.DEFAULT_EVAL_SEED,
    action_seed: int = 1,
    batch: int = 32,
    method: Optional[str] = None,
    episode_starts: bool = False,
    scenes: Optional[str] = None,
) -> dict[str, Any]:
    """Runs ``policy`` on the protocol's episodes and returns the report in
    eval.json's format (per setting: ``episodes``, ``success_rate``, ``spl``,
    ``mean_length``, ``mean_shortest`` and every episode's record).

    ``policy(obs)`` gets a batch of up to ``batch`` observations (the environment's
    observation dict, each array with a leading batch axis; row r is the same
    lockstep slot throughout, a new episode starting in it when one ends) and
    returns either logits, float ``(B, A)``, from which the action is sampled with
    the episode's own RNG exactly as ``learner eval`` samples a network's softmax,
    or actions, integer ``(B,)``. With ``episode_starts=True`` it is called as
    ``policy(obs, first)``, ``first[r]`` marking the rows whose episode begins (to
    reset a recurrent state). Rows whose list has run out still get observations;
    their outputs are ignored. ``policy="random"`` is the uniform random baseline
    (``learner eval-random``: the same records, episode for episode).

    ``settings`` defaults to :data:`SETTINGS`; ``method`` names the report's row in
    ``learner table`` (default ``Random`` for the baseline, else ``Python``).
    """
    num_actions = 5 if stop else 4
    if isinstance(policy, str):
        if policy != "random":
            raise ValueError(f"unknown policy {policy!r}; give a callable or 'random'")
        policy = UniformPolicy(num_actions)
        method = method or "Random"
    if not callable(policy):
        raise ValueError(f"policy must be callable (obs -> logits or actions), got {policy!r}")
    if isinstance(settings, str):
        settings = [settings]
    text = _native.evaluate(
        policy,
        room,
        list(settings if settings is not None else SETTINGS),
        world,
        world_file,
        world_seed,
        bool(stop),
        episodes,
        eval_seed,
        action_seed,
        batch,
        method or "Python",
        bool(episode_starts),
        scenes,
    )
    return json.loads(text)


def save_report(report: dict[str, Any], path: Union[str, Path]) -> None:
    """Writes ``report`` as eval.json (``learner table`` reads it beside RESULTS.md's)."""
    Path(path).write_text(json.dumps(report) + "\n")


def summary(report: dict[str, Any]) -> str:
    """One line per setting: ``seen-known  SPL 2.4%  SR 3.5%  N 1250``."""
    lines = []
    for entry in report["settings"]:
        s = entry["setting"]
        slug = f"{s['scenes']}-{s['objects'].lower()}" + (
            "-any-start" if s.get("starts") == "any-start" else ""
        )
        lines.append(
            f"{slug:<24} SPL {100 * entry['spl']:5.1f}%  SR {100 * entry['success_rate']:5.1f}%"
            f"  mean length {entry['mean_length']:6.1f} (L {entry['mean_shortest']:4.1f})"
            f"  N {entry['episodes']}"
        )
    return "\n".join(lines)
