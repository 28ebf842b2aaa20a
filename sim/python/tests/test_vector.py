"""The vector environment against Gymnasium's own SyncVectorEnv over single
environments (same seeds), in every autoreset mode, on one thread and several."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import priornav

N = 6


def assert_same(a, b, path="infos"):
    """Equal values: arrays element for element (dtype included), dicts key for key."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), f"{path}: {sorted(a)} vs {sorted(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), f"{path}: {type(b)}"
        assert a.dtype == b.dtype, f"{path}: {a.dtype} vs {b.dtype}"
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


def run_both(mode, threads=1, stop=True, steps=400, room="bathroom", **kwargs):
    ours = priornav.PriorNavVectorEnv(
        N, room, stop=stop, autoreset_mode=mode, num_threads=threads, **kwargs
    )
    reference = SyncVectorEnv(
        [lambda: priornav.PriorNavEnv(room, stop=stop, **kwargs) for _ in range(N)],
        autoreset_mode=mode,
    )
    assert ours.single_observation_space == reference.single_observation_space
    assert ours.action_space == reference.action_space
    rng = np.random.default_rng(7)
    out = [ours.reset(seed=11), reference.reset(seed=11)]
    assert_same(out[0][0], out[1][0], "reset obs")
    assert_same(out[0][1], out[1][1], "reset infos")
    endings = 0
    for t in range(steps):
        actions = rng.integers(0, ours.single_action_space.n, size=N)
        a = ours.step(actions)
        b = reference.step(actions)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "infos"), a, b):
            assert_same(x, y, f"step {t} {name}")
        endings += int(np.sum(a[2] | a[3]))
        if mode is AutoresetMode.DISABLED and (a[2] | a[3]).any():
            mask = a[2] | a[3]
            r = ours.reset(options={"reset_mask": mask}), reference.reset(options={"reset_mask": mask})
            assert_same(r[0], r[1], f"masked reset {t}")
    assert endings >= N, "too few episode ends to test the autoreset"


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_the_vector_env_equals_sync_vector_env_over_single_envs(mode):
    run_both(mode)


def test_several_threads_step_the_same_as_one():
    run_both(AutoresetMode.NEXT_STEP, threads=3, stop=False, room="kitchen", steps=250)


def test_without_stop_and_in_another_world():
    run_both(AutoresetMode.SAME_STEP, stop=False, room="living_room", steps=250, world="anchor")


def test_make_vec_returns_it_with_its_autoreset_mode():
    envs = gym.make_vec("priornav/Kitchen-v2", num_envs=64, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, priornav.PriorNavVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, infos = envs.reset(seed=0)
    assert obs["visual"].shape == (64, 4, 272) and obs["target"].dtype == np.int64
    obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert reward.dtype == np.float64 and terminated.dtype == np.bool_
    same = gym.make_vec(
        "priornav/Kitchen-v2",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        stop=True,
    )
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert same.single_action_space.n == 5


def test_copy_false_reuses_its_arrays_and_copy_true_does_not():
    shared = priornav.PriorNavVectorEnv(4, "kitchen", copy=False)
    first, _ = shared.reset(seed=1)
    second = shared.step(np.zeros(4, dtype=np.int64))[0]
    assert first["visual"] is second["visual"]
    fresh = priornav.PriorNavVectorEnv(4, "kitchen")
    first, _ = fresh.reset(seed=1)
    second = fresh.step(np.zeros(4, dtype=np.int64))[0]
    assert first["visual"] is not second["visual"]
    assert not np.shares_memory(first["visual"], second["visual"])


def test_actions_of_any_integer_dtype_are_taken():
    envs = priornav.PriorNavVectorEnv(3, "bedroom")
    envs.reset(seed=2)
    for dtype in (np.int8, np.uint16, np.int32, np.int64):
        envs.step(np.array([0, 1, 2], dtype=dtype))
    envs.step([0, 3, 1])


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_copy_false_gives_the_same_values_as_copy_true(mode):
    fresh = priornav.PriorNavVectorEnv(5, "bathroom", stop=True, autoreset_mode=mode)
    shared = priornav.PriorNavVectorEnv(5, "bathroom", stop=True, autoreset_mode=mode, copy=False)
    assert_same(fresh.reset(seed=4), shared.reset(seed=4))
    rng = np.random.default_rng(1)
    for t in range(120):
        actions = rng.integers(0, 5, size=5)
        a, b = fresh.step(actions), shared.step(actions)
        b = ({k: v.copy() for k, v in b[0].items()}, *b[1:4], {k: v.copy() for k, v in b[4].items()})
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "infos"), a, b):
            assert_same(x, y, f"step {t} {name}")
        if mode is AutoresetMode.DISABLED and (a[2] | a[3]).any():
            mask = a[2] | a[3]
            assert_same(fresh.reset(options={"reset_mask": mask}), shared.reset(options={"reset_mask": mask}))


def test_step_many_is_the_same_steps():
    one = priornav.PriorNavVectorEnv(4, "kitchen", copy=False)
    many = priornav.PriorNavVectorEnv(4, "kitchen", copy=False)
    one.reset(seed=3)
    many.reset(seed=3)
    actions = np.random.default_rng(2).integers(0, 4, size=(50, 4), dtype=np.int64)
    for row in actions:
        one.step(row)
    many._native.step_many(actions)
    after = many.step(np.zeros(4, dtype=np.int64))[0]
    before = one.step(np.zeros(4, dtype=np.int64))[0]
    assert_same(dict(after), dict(before))
