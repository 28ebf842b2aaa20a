"""priornav: the worlds of *Visual Semantic Navigation using Scene Priors* (Yang et
al., ICLR 2019) as Gymnasium environments, stepped in Rust.

Importing the package registers one id per room and world::

    import gymnasium, priornav
    env = gymnasium.make("priornav/Kitchen-v2", split="train", objects="known", stop=True)
    envs = gymnasium.make_vec("priornav/Kitchen-v2", num_envs=64,
                              vectorization_mode="vector_entry_point")

===================================== ======================================
id                                    world (docs/WORLD.md)
===================================== ======================================
``priornav/{Room}-v2``                v2, the default
``priornav/{Room}-v1``                v1, the first world
``priornav/{Room}Anchor-v2``          anchor, the positive control
``priornav/{Room}AnchorSpread-v2``    anchor-spread
``priornav/{Room}AnchorSpreadBathroom-v2``  anchor-spread-bathroom
===================================== ======================================

``{Room}`` is ``Kitchen``, ``LivingRoom``, ``Bedroom`` or ``Bathroom``; any world
definition file is ``world_file="my-world.json"`` with any id (it replaces the id's
world). Also here: :func:`priors` (the knowledge graph, word vectors and detectors),
:func:`eval_episodes` and :func:`evaluate` (the evaluation protocol).
"""

from __future__ import annotations

import json
from typing import Optional

import gymnasium as gym

from . import _native
from .env import ACTION_NAMES, PriorNavEnv, observation_space
from .errors import ResetNeeded
from .priors import Priors, priors
from .protocol import SETTINGS, EvalEpisode, UniformPolicy, eval_episodes, evaluate, save_report, summary
from .vector import PriorNavVectorEnv

__version__ = "0.1.0"

#: The 53 target categories in knowledge-graph node order (the ``target`` index).
CATEGORIES: tuple[str, ...] = tuple(dict(_native.names())["categories"])
#: Room names as the constructors take them.
ROOMS: tuple[str, ...] = tuple(dict(_native.names())["rooms"])
#: World names as ``world=`` takes them.
WORLDS: tuple[str, ...] = tuple(dict(_native.names())["worlds"])
DEFAULT_WORLD_SEED: int = _native.DEFAULT_WORLD_SEED

_ROOM_IDS = {"kitchen": "Kitchen", "living_room": "LivingRoom", "bedroom": "Bedroom", "bathroom": "Bathroom"}
_WORLD_IDS = {
    "v1": "-v1",
    "v2": "-v2",
    "anchor": "Anchor-v2",
    "anchor-spread": "AnchorSpread-v2",
    "anchor-spread-bathroom": "AnchorSpreadBathroom-v2",
}


def world_definition(
    world: Optional[str] = None, *, world_file: Optional[str] = None, world_seed: int = _native.DEFAULT_WORLD_SEED
) -> dict:
    """A world definition as a dict: the ``world`` object of a run's config.json.
    Edit it, save it as JSON and pass the file as ``world_file=`` (or to ``learner
    train --world-file``)."""
    return json.loads(_native.world_definition(world, world_file, world_seed))


def env_id(room: str, world: str = "v2") -> str:
    """The registered id of ``room`` in ``world``: ``env_id("living_room", "anchor")``
    is ``"priornav/LivingRoomAnchor-v2"``."""
    if room not in _ROOM_IDS:
        raise ValueError(f"unknown room {room!r}; valid rooms: {', '.join(_ROOM_IDS)}")
    if world not in _WORLD_IDS:
        raise ValueError(f"unknown world {world!r}; valid worlds: {', '.join(_WORLD_IDS)}")
    return f"priornav/{_ROOM_IDS[room]}{_WORLD_IDS[world]}"


#: Every registered id.
ENV_IDS: tuple[str, ...] = tuple(env_id(r, w) for w in _WORLD_IDS for r in _ROOM_IDS)


def _register() -> None:
    for world in _WORLD_IDS:
        for room in _ROOM_IDS:
            id = env_id(room, world)
            if id in gym.registry:
                continue
            gym.register(
                id=id,
                entry_point="priornav.env:PriorNavEnv",
                vector_entry_point="priornav.vector:PriorNavVectorEnv",
                kwargs={"room": room, "world": world},
            )


_register()

__all__ = [
    "ACTION_NAMES",
    "CATEGORIES",
    "DEFAULT_WORLD_SEED",
    "ENV_IDS",
    "EvalEpisode",
    "PriorNavEnv",
    "PriorNavVectorEnv",
    "Priors",
    "ROOMS",
    "ResetNeeded",
    "SETTINGS",
    "UniformPolicy",
    "WORLDS",
    "env_id",
    "eval_episodes",
    "evaluate",
    "observation_space",
    "priors",
    "save_report",
    "summary",
    "world_definition",
]
