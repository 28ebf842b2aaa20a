"""Type stubs of the extension module (Rust, sim/python/src/). Use the Python layer
(`priornav.PriorNavEnv`, `priornav.PriorNavVectorEnv`, `priornav.priors`,
`priornav.evaluate`): it declares the spaces and Gymnasium's conventions."""

from typing import Any, Callable, Optional

import numpy as np

DEFAULT_WORLD_SEED: int
DEFAULT_EVAL_SEED: int
DEFAULT_EPISODES: int

class ResetNeeded(RuntimeError): ...

class Env:
    def __init__(
        self,
        room: str,
        world: Optional[str] = None,
        world_file: Optional[str] = None,
        world_seed: int = ...,
        split: str = "train",
        objects: str = "known",
        stop: bool = False,
        step_limit: Optional[int] = None,
        history: int = 4,
        detector_noise: float = 0.02,
        scenes: Optional[str] = None,
    ) -> None: ...
    def reset(
        self, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, Any], dict[str, Any]]: ...
    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> np.ndarray: ...
    @property
    def seeded(self) -> bool: ...
    @property
    def scene_indices(self) -> list[int]: ...
    @property
    def pose(self) -> Optional[tuple[int, int, int]]: ...
    @property
    def running(self) -> bool: ...

class VecEnv:
    def __init__(
        self,
        num_envs: int,
        room: str,
        world: Optional[str] = None,
        world_file: Optional[str] = None,
        world_seed: int = ...,
        split: str = "train",
        objects: str = "known",
        stop: bool = False,
        step_limit: Optional[int] = None,
        history: int = 4,
        detector_noise: float = 0.02,
        scenes: Optional[str] = None,
        autoreset_mode: str = "NextStep",
        num_threads: int = 1,
        copy: bool = True,
    ) -> None: ...
    def reset(
        self, seeds: list[Optional[int]], mask: Optional[list[bool]] = None
    ) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]: ...
    def step(
        self, actions: np.ndarray
    ) -> tuple[
        tuple[np.ndarray, ...], np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...], np.ndarray, bool
    ]: ...
    def step_many(self, actions: np.ndarray) -> float: ...
    def finals(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]: ...
    def render(self, index: int) -> np.ndarray: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...

def priors(
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = ...,
    graph: str = "mined",
    graph_file: Optional[str] = None,
) -> dict[str, Any]: ...
def eval_episodes(
    room: str,
    setting: str,
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = ...,
    episodes: int = ...,
    eval_seed: int = ...,
    scenes: Optional[str] = None,
) -> list[tuple[int, str, int, int, int]]: ...
def evaluate(
    policy: Callable[..., Any],
    room: str,
    settings: list[str],
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = ...,
    stop: bool = False,
    episodes: int = ...,
    eval_seed: int = ...,
    action_seed: int = ...,
    batch: int = 32,
    method: str = "Python",
    episode_starts: bool = False,
    scenes: Optional[str] = None,
) -> str: ...
def names() -> list[tuple[str, list[str]]]: ...
def layout(
    room: str,
    world: Optional[str] = None,
    world_file: Optional[str] = None,
    world_seed: int = ...,
    stop: bool = False,
    step_limit: Optional[int] = None,
    history: int = 4,
) -> tuple[int, int, int, int, int, int, list[str]]: ...
def word_vectors(
    world: Optional[str] = None, world_file: Optional[str] = None, world_seed: int = ...
) -> np.ndarray: ...
def world_definition(
    world: Optional[str] = None, world_file: Optional[str] = None, world_seed: int = ...
) -> str: ...
def _panic_for_tests() -> None: ...
