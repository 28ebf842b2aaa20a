"""`PriorNavVectorEnv`: N sub-environments of one room stepped in Rust in one call.

Each ``step`` checks the actions, releases the GIL and steps every sub-environment
(on ``num_threads`` threads when asked), each writing its row of the batch arrays:
no Python object is made per sub-environment per step. It behaves exactly as
``gymnasium.vector.SyncVectorEnv`` over ``PriorNavEnv``s with the same seeds (the tests
compare them step for step): the same observations, rewards, terminations,
truncations and infos, in each of Gymnasium's three autoreset modes. Sub-environment
``i`` of ``reset(seed=s)`` is ``PriorNavEnv.reset(seed=s + i)``.

Infos are Gymnasium's vector infos: one array per key with its ``_key`` mask
(``success``, ``scene_index``, ``target``, ``target_name``, ``shortest_path_length``,
``steps``, and ``spl`` for the sub-environments whose episode ended this step; in
same-step mode the ended episodes' ``final_obs`` and ``final_info`` instead).

With ``copy=False`` the arrays (and, in the next-step and disabled modes, the
observation and info dicts) returned are the environment's own and every call
overwrites them: no allocation per step, the fastest way to feed a rollout buffer
that copies them anyway. The default returns new arrays every call, as
``SyncVectorEnv`` does.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _native
from .env import ACTION_NAMES, native_seed, observation_space
from .errors import ResetNeeded

_OBS_KEYS = ("visual", "scores", "detector_geometry", "target", "target_vector")
_INFO_KEYS = ("success", "scene_index", "target", "shortest_path_length", "steps", "spl")
_CATEGORY_NAMES = np.array(dict(_native.names())["categories"], dtype=object)


class PriorNavVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments of one room in lockstep; see the module's
    documentation. Takes ``PriorNavEnv``'s arguments, and:

    Args:
        num_envs: the number of sub-environments.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default),
            ``SAME_STEP`` or ``DISABLED`` (or their string values).
        num_threads: threads that step the sub-environments (1: the calling thread).
        copy: return new arrays every call (``False``: the same arrays, overwritten).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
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
        autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP,
        num_threads: int = 1,
        copy: bool = True,
        render_mode: Optional[str] = None,
    ) -> None:
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"unknown autoreset_mode {autoreset_mode!r}; valid: "
                + ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
            ) from None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: None, 'rgb_array'")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if world_file is not None:
            world = None  # the file replaces the id's world
        self._native = _native.VecEnv(
            int(num_envs),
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
            mode.value,
            int(num_threads),
            bool(copy),
        )
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.room, self.split, self.objects, self.stop = room, split, objects, bool(stop)
        self.action_names = ACTION_NAMES[: 5 if self.stop else 4]
        self.single_observation_space = observation_space(
            room, world, world_file=world_file, world_seed=world_seed, stop=stop, history=history
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.single_action_space = spaces.Discrete(len(self.action_names))
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = np.zeros(self.num_envs, dtype=bool)
        self._num_actions = len(self.action_names)
        self._action_shape = (self.num_envs,)
        self._copy = bool(copy)
        # copy=False: the observation and info dicts handed out every step.
        self._shared = None

    # -- reset -------------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: Union[int, Sequence[Optional[int]], None] = None,
        options: Optional[dict[str, Any]] = None,
    ):
        """Resets every sub-environment, or those of ``options["reset_mask"]`` (a
        bool array of shape ``(num_envs,)``, for the disabled autoreset mode).
        ``seed``: None, an int (sub-environment i gets ``seed + i``) or one seed
        (or None) per sub-environment."""
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        n = self.num_envs
        if seed is None:
            seeds: list[Optional[int]] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(
                    f"seed must be None, an int or {n} seeds (one per sub-environment); got {len(seeds)}"
                )
        mask = None
        options = dict(options or {})
        if "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(
                    f"options['reset_mask'] must be a bool numpy array of shape ({n},), got {mask!r}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] resets no sub-environment")
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; the vector environment takes only 'reset_mask'"
            )
        active = np.ones(n, dtype=bool) if mask is None else mask
        for i in range(n):
            if seeds[i] is None and active[i] and not self._seeded[i]:
                seeds[i] = int(self.np_random.integers(0, 2**63))
            if seeds[i] is not None:
                self._seeded[i] = True
        try:
            obs, info = self._native.reset(
                [native_seed(s) for s in seeds], None if mask is None else mask.tolist()
            )
        except _native.ResetNeeded as error:
            raise ResetNeeded(str(error)) from None
        return dict(zip(_OBS_KEYS, obs)), self._infos(info, active.copy(), None)

    # -- step --------------------------------------------------------------------------

    def step(self, actions):
        """Steps every sub-environment; ``actions`` holds one integer per
        sub-environment."""
        if not (
            type(actions) is np.ndarray
            and actions.dtype == np.int64
            and actions.shape == self._action_shape
        ):
            actions = np.asarray(actions)
            if actions.dtype.kind not in "iu" or actions.shape != self._action_shape:
                raise ValueError(
                    f"actions must be integers of shape ({self.num_envs},) in 0..{self._num_actions}, "
                    f"got an array of dtype {actions.dtype} and shape {actions.shape}"
                )
            actions = actions.astype(np.int64)
        try:
            obs, reward, terminated, truncated, info, ended, any_ended = self._native.step(actions)
        except _native.ResetNeeded as error:
            raise ResetNeeded(str(error)) from None
        if not self._copy and self.autoreset_mode is not AutoresetMode.SAME_STEP:
            return self._shared_step(obs, reward, terminated, truncated, info, ended, any_ended)
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            infos = self._infos(info, None, None)
            if any_ended:
                self._add_finals(infos, ended)
        else:
            infos = self._infos(info, None, ended if any_ended else None)
        return dict(zip(_OBS_KEYS, obs)), reward, terminated, truncated, infos

    def _shared_step(self, obs, reward, terminated, truncated, info, ended, any_ended):
        """``copy=False``: the same observation and info dicts every step, their
        arrays overwritten in place (only ``spl`` comes and goes)."""
        if self._shared is None:
            infos = self._infos(info, None, None)
            self._shared = (dict(zip(_OBS_KEYS, obs)), infos, infos["target_name"])
        shared_obs, infos, names = self._shared
        _CATEGORY_NAMES.take(info[2], out=names)
        if any_ended:
            infos["spl"], infos["_spl"] = info[5], ended
        else:
            infos.pop("spl", None)
            infos.pop("_spl", None)
        return shared_obs, reward, terminated, truncated, infos

    # -- batches -----------------------------------------------------------------------

    def _infos(self, arrays, present, ended) -> dict[str, Any]:
        """Gymnasium's vector infos: each key's array and its ``_key`` mask; rows
        outside ``present`` (all rows when None) carry no info; ``spl`` where
        ``ended`` (when given)."""
        success, scene_index, target, shortest, steps, spl = arrays
        if present is None:
            names = _CATEGORY_NAMES.take(target)
            masks = np.ones((6, self.num_envs), dtype=bool)
        else:
            names = np.full(self.num_envs, None, dtype=object)
            names[present] = _CATEGORY_NAMES[target[present]]
            masks = np.repeat(present[None, :], 6, axis=0)
        infos: dict[str, Any] = {
            "success": success,
            "_success": masks[0],
            "scene_index": scene_index,
            "_scene_index": masks[1],
            "target": target,
            "_target": masks[2],
            "target_name": names,
            "_target_name": masks[3],
            "shortest_path_length": shortest,
            "_shortest_path_length": masks[4],
            "steps": steps,
            "_steps": masks[5],
        }
        if ended is not None:
            infos["spl"] = np.where(ended, spl, 0.0)
            infos["_spl"] = ended.copy()
        return infos

    def _add_finals(self, infos: dict[str, Any], ended: np.ndarray) -> None:
        """Same-step mode: the ended episodes' last observations and infos."""
        final_obs_arrays, final_info_arrays = self._native.finals()
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(ended):
            final_obs[i] = {
                key: (array[i].copy() if key != "target" else array[i])
                for key, array in zip(_OBS_KEYS, final_obs_arrays)
            }
        final_info = self._infos(tuple(a.copy() for a in final_info_arrays), ended, ended)
        for key in _INFO_KEYS[:-1]:
            final_info[key] = np.where(ended, final_info[key], 0).astype(final_info[key].dtype)
        infos["final_obs"], infos["_final_obs"] = final_obs, ended.copy()
        infos["final_info"], infos["_final_info"] = final_info, ended.copy()

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """One top-down picture per sub-environment (``rgb_array`` mode)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        return tuple(self._native.render(i) for i in range(self.num_envs))

    @property
    def num_threads(self) -> int:
        return self._native.num_threads
