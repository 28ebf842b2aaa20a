"""`PriorNavEnv`: one priornav room as a `gymnasium.Env`.

The agent finds a target category in a room it may never have seen (Yang et al.,
ICLR 2019, "Visual Semantic Navigation using Scene Priors"). Each episode draws a
scene of the split, a target among the object split's categories present there and a
start pose at least the world's minimum distance from seeing it, exactly as
`learner train` draws training episodes (docs/WORLD.md, docs/PROTOCOL.md).

Observation (a ``Dict``; every array float32 within its bounds):

==================== ===================== ===============================================
key                  space                 what
==================== ===================== ===============================================
``visual``           Box([-1, 1], (H, F))  the last H = 4 frames, oldest first; a frame is
                                           16 rays x (2A + 1) = 272 floats (A = 8): the
                                           hit's appearance, the small object's on it,
                                           the depth / 5 m
``scores``           Box([0, 1], (C,))     the detector scores, with ±0.02 noise
``detector_geometry`` Box([-1, 1], (3, C)) for each score the sine and cosine of its ray's
                                           bearing and the ray's depth / 5 m
``target``           Discrete(53)          the target category (knowledge-graph node)
``target_vector``    Box((D,))             the target's name vector (GloVe 50-d, or the
                                           anchor worlds' random vectors)
==================== ===================== ===============================================

Actions: ``Discrete(4)`` (MoveAhead, MoveBack, RotateLeft, RotateRight) or, with
``stop=True``, ``Discrete(5)`` (and Stop); ``env.unwrapped.action_names`` names them.
Rewards: +10 on success, -0.01 on every other step. ``terminated`` on success (the
target visible: within 1 m, in the 90° field of view, in line of sight; with Stop, at
Stop, successful or not); ``truncated`` at the step limit (100, living rooms 200).
``info``: ``success``, ``scene_index``, ``target`` and ``target_name``,
``shortest_path_length`` (L, the fewest actions to success from the start), ``steps``,
and on the step that ends the episode ``spl`` = S * L / max(P, L).
"""

from __future__ import annotations

from typing import Any, Optional, SupportsInt

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native
from .errors import ResetNeeded

#: The action names in index order; without Stop the first four.
ACTION_NAMES = ("MoveAhead", "MoveBack", "RotateLeft", "RotateRight", "Stop")

_SEED_MODULUS = 2**64


def native_seed(seed: Optional[int]) -> Optional[int]:
    """A Gymnasium seed (any non-negative int) as the native layer's u64."""
    return None if seed is None else int(seed) % _SEED_MODULUS


def observation_space(
    room: str = "kitchen",
    world: Optional[str] = None,
    *,
    world_file: Optional[str] = None,
    world_seed: int = _native.DEFAULT_WORLD_SEED,
    stop: bool = False,
    history: int = 4,
) -> spaces.Dict:
    """The observation space of an environment of these settings."""
    history, frame_len, detectors, word_dim, _, _, _ = _native.layout(
        room, world, world_file, world_seed, stop, None, history
    )
    words = _native.word_vectors(world, world_file, world_seed)
    return spaces.Dict(
        {
            "visual": spaces.Box(-1.0, 1.0, (history, frame_len), np.float32),
            "scores": spaces.Box(0.0, 1.0, (detectors,), np.float32),
            "detector_geometry": spaces.Box(-1.0, 1.0, (3, detectors), np.float32),
            "target": spaces.Discrete(words.shape[0]),
            "target_vector": spaces.Box(
                words.min(axis=0), words.max(axis=0), (word_dim,), np.float32
            ),
        }
    )


class PriorNavEnv(gym.Env):
    """One room of a priornav world; see the module's documentation.

    Args:
        room: ``kitchen``, ``living_room``, ``bedroom`` or ``bathroom``.
        world: ``v1``, ``v2`` (the default), ``anchor``, ``anchor-spread`` or
            ``anchor-spread-bathroom`` (docs/WORLD.md).
        world_file: a JSON world definition (a run's config.json ``world`` object)
            instead of ``world``; checked as ``learner train --world-file`` checks it.
        world_seed: the seed the scenes are generated from (20190506 everywhere in
            RESULTS.md).
        split: the scenes episodes are drawn from: ``train`` (1-20), ``val`` (21-25)
            or ``test`` (26-30).
        objects: ``known`` (the room's training targets) or ``novel`` ones.
        stop: with the Stop action (the paper's Table 1): success needs Stop.
        step_limit: actions per episode; default the room's (100, living room 200).
        history: frames in ``visual`` (the paper's 4).
        detector_noise: half-width of the uniform noise on each detector score.
        scenes: a scene directory (``sim export --split``'s format) instead of the
            built-in scenes.
        render_mode: ``None`` or ``"rgb_array"`` (the top-down picture).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        room: str = "kitchen",
        world: Optional[str] = None,
        *,
        world_file: Optional[str] = None,
        world_seed: int = _native.DEFAULT_WORLD_SEED,
        split: str = "train",
        objects: str = "known",
        stop: bool = False,
        step_limit: Optional[int] = None,
        history: int = 4,
        detector_noise: float = 0.02,
        scenes: Optional[str] = None,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: None, "
                + ", ".join(repr(m) for m in self.metadata["render_modes"])
            )
        if world_file is not None:
            world = None  # the file replaces the id's world
        self._native = _native.Env(
            room,
            world,
            world_file,
            world_seed,
            split,
            objects,
            bool(stop),
            step_limit,
            history,
            detector_noise,
            scenes,
        )
        self.room = room
        self.world = world if world is not None else (None if world_file else "v2")
        self.world_file = world_file
        self.split = split
        self.objects = objects
        self.stop = bool(stop)
        self.render_mode = render_mode
        self.observation_space = observation_space(
            room, world, world_file=world_file, world_seed=world_seed, stop=stop, history=history
        )
        self.action_names = ACTION_NAMES[: 5 if self.stop else 4]
        self.action_space = spaces.Discrete(len(self.action_names))
        _, _, _, _, _, self.step_limit, self.detector_classes = _native.layout(
            room, world, world_file, world_seed, stop, step_limit, history
        )

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Starts an episode.

        ``seed`` reseeds the episode stream (scene, target, start pose and detector
        noise): the same seed gives the same episode, and the episodes after it
        follow from it. Without a seed the next episode of the stream is drawn (the
        first one seeded from ``self.np_random``). ``options`` may name the episode:
        ``{"scene": 7, "target": "Mug"}``, and optionally ``"start": (x, y,
        heading)`` (else a start pose is drawn).
        """
        super().reset(seed=seed)
        if seed is None and not self._native.seeded:
            seed = int(self.np_random.integers(0, 2**63))
        return self._native.reset(native_seed(seed), options)

    def step(self, action: SupportsInt):
        """``(observation, reward, terminated, truncated, info)``."""
        try:
            return self._native.step(action)
        except _native.ResetNeeded as error:
            raise ResetNeeded(str(error)) from None

    def render(self) -> Optional[np.ndarray]:
        """The top-down picture, ``(height, width, 3)`` uint8, in ``rgb_array`` mode."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() without a render_mode: create the environment with render_mode='rgb_array'"
            )
            return None
        try:
            return self._native.render()
        except _native.ResetNeeded as error:
            raise ResetNeeded(str(error)) from None

    @property
    def scene_indices(self) -> list[int]:
        """The benchmark indices of the scenes episodes are drawn from."""
        return self._native.scene_indices

    @property
    def pose(self) -> Optional[tuple[int, int, int]]:
        """The agent's ``(x, y, heading)`` (heading 0 = north, clockwise, 45° steps)."""
        return self._native.pose
