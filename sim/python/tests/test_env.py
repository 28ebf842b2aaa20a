"""The single environment: Gymnasium's own checker on every id, seeding, the
episode rules, rendering, and a Python episode against sim::env::Env's."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import priornav


@pytest.mark.parametrize("env_id", priornav.ENV_IDS)
def test_gymnasiums_env_checker_passes_for_every_room_and_world(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.close()


def test_check_env_passes_with_stop_on_other_splits():
    for split, objects in (("test", "novel"), ("val", "known")):
        check_env(priornav.PriorNavEnv("bedroom", split=split, objects=objects, stop=True))


def test_the_issues_example_runs():
    env = gym.make("priornav/Kitchen-v2", split="train", objects="known", stop=True)
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(0)
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.unwrapped.action_names[4] == "Stop"
    assert reward == pytest.approx(-0.01) and not terminated and not truncated
    assert set(info) >= {"success", "scene_index", "target_name", "shortest_path_length"}


def test_spaces_have_the_documented_shapes():
    env = priornav.PriorNavEnv("kitchen")
    space = env.observation_space
    assert space["visual"].shape == (4, 272) and space["visual"].dtype == np.float32
    assert space["scores"].shape == space["detector_geometry"].shape[1:] == (30,)
    assert space["target"].n == 53 and space["target_vector"].shape == (50,)
    assert env.action_space.n == 4 and env.step_limit == 100
    anchor = priornav.PriorNavEnv("kitchen", "anchor")
    assert anchor.observation_space["scores"].shape == (53,)
    assert priornav.PriorNavEnv("living_room").step_limit == 200


def episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for action in actions:
        out.append(env.step(action))
        if out[-1][2] or out[-1][3]:
            break
    return out


def same_steps(a, b):
    assert len(a) == len(b)
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(a, b):
        for key in o1:
            np.testing.assert_array_equal(o1[key], o2[key])
        assert (r1, te1, tr1, i1) == (r2, te2, tr2, i2)


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    env = priornav.PriorNavEnv("kitchen")
    actions = np.random.default_rng(0).integers(0, 4, size=60)
    first = episode(env, 5, actions)
    same_steps(first, episode(env, 5, actions))
    same_steps(first, episode(priornav.PriorNavEnv("kitchen"), 5, actions))
    other = [episode(env, seed, actions)[0][4] for seed in range(6, 12)]
    assert any(info != first[0][4] for info in other)
    # After a seeded reset, unseeded resets follow the seed.
    env.reset(seed=9)
    follow = [env.reset()[1] for _ in range(3)]
    env.reset(seed=9)
    assert follow == [env.reset()[1] for _ in range(3)]


def test_episodes_follow_the_rules():
    env = priornav.PriorNavEnv("bathroom", stop=True, step_limit=7)
    obs, info = env.reset(seed=3)
    assert info["steps"] == 0 and not info["success"] and info["scene_index"] in range(1, 21)
    assert info["target_name"] == priornav.CATEGORIES[obs["target"]]
    assert info["target_name"] in priornav.priors().known["bathroom"]
    for step in range(1, 8):
        obs, reward, terminated, truncated, info = env.step(2)  # rotating never succeeds here
        assert info["steps"] == step
        if step < 7:
            assert (reward, terminated, truncated) == (-0.01, False, False) and "spl" not in info
    assert truncated and not terminated and info["spl"] == 0.0
    # Stop ends the episode, successful or not.
    env.reset(seed=4)
    _, reward, terminated, truncated, info = env.step(4)
    assert terminated and not truncated and info["spl"] in (0.0, 1.0)
    assert reward == (10.0 if info["success"] else -0.01)


def test_an_episode_can_be_named_by_the_reset_options():
    env = priornav.PriorNavEnv("kitchen", objects="novel", split="test")
    target = priornav.priors().novel["kitchen"][0]
    for scene in env.scene_indices:
        try:
            obs, info = env.reset(options={"scene": scene, "target": target})
        except ValueError:
            continue  # not a target in this scene
        assert (info["scene_index"], info["target_name"]) == (scene, target)
        x, y, heading = env.pose
        obs2, info2 = env.reset(options={"scene": scene, "target": target, "start": (x, y, heading)})
        np.testing.assert_array_equal(obs["visual"], obs2["visual"])
        break
    else:
        pytest.fail(f"{target} is in no test kitchen")


def test_render_returns_the_top_down_picture():
    env = gym.make("priornav/Bedroom-v2", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 200 and frame.shape[1] > 200 and frame.std() > 10


def test_the_anchor_spread_bathroom_uses_its_layouts_object_split():
    layout = priornav.priors("anchor-spread-bathroom")
    standard = priornav.priors("v2")
    assert layout.novel["bathroom"] != standard.novel["bathroom"]
    assert len(layout.novel["bathroom"]) == 4
    env = priornav.PriorNavEnv("bathroom", "anchor-spread-bathroom", objects="novel", split="test")
    seen = {env.reset(seed=s)[1]["target_name"] for s in range(40)}
    assert seen <= set(layout.novel["bathroom"]) and len(seen) > 1


def test_a_python_episode_equals_the_rust_envs(rust_episodes):
    """sim::env::Env stepped in Rust by the system test (same world, seed scheme and
    actions) against PriorNavEnv: every observation float, reward and ending."""
    recorded = json.loads(rust_episodes.read_text())
    assert len(recorded) >= 4
    for case in recorded:
        env = priornav.PriorNavEnv(case["room"], case["world"], stop=case["stop"])
        obs, info = env.reset(seed=case["seed"])
        assert (info["scene_index"], info["target_name"]) == (case["scene_index"], case["target"])
        assert info["shortest_path_length"] == case["shortest"]
        for step in case["steps"]:
            np.testing.assert_array_equal(obs["visual"].ravel(), np.array(step["visual"], np.float32))
            readings = np.concatenate([obs["scores"], obs["detector_geometry"].ravel()])
            np.testing.assert_array_equal(readings, np.array(step["scores"], np.float32))
            if step["action"] is None:
                break
            obs, reward, terminated, truncated, info = env.step(step["action"])
            assert np.float32(reward) == np.float32(step["reward"])
            assert terminated or truncated if step["done"] else not (terminated or truncated)
            assert info["success"] == step["success"]
