"""Bad input raises a Python exception naming the problem; nothing kills the
interpreter."""

from __future__ import annotations

import json
import subprocess

import gymnasium as gym
import numpy as np
import pytest

import priornav
from priornav import _native


@pytest.fixture
def env():
    env = priornav.PriorNavEnv("kitchen", stop=True)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("action", [5, -1, 99, 2**70])
def test_an_action_out_of_range_is_a_value_error(env, action):
    with pytest.raises(ValueError, match="out of range.*Discrete\\(5\\)"):
        env.step(action)


@pytest.mark.parametrize("action", [1.0, "0", None, [0], np.array([0, 1]), True])
def test_an_action_of_the_wrong_type_is_a_value_error(env, action):
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(action)


def test_numpy_integers_are_actions(env):
    for action in (np.int64(1), np.uint8(2), np.array(3)):
        env.step(action)


def test_step_before_reset_and_after_the_end_need_a_reset():
    env = priornav.PriorNavEnv("kitchen", stop=True)
    with pytest.raises(priornav.ResetNeeded, match="reset"):
        env.step(0)
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("priornav/Kitchen-v2").step(0)  # Gymnasium's order enforcing says it first
    env.reset(seed=1)
    env.step(4)  # Stop ends the episode
    with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
        env.step(0)
    env.reset()
    env.step(0)


def test_the_vector_env_refuses_bad_actions_and_steps_before_reset():
    envs = priornav.PriorNavVectorEnv(3, "kitchen")
    with pytest.raises(priornav.ResetNeeded):
        envs.step(np.zeros(3, dtype=np.int64))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\[1\] = 4 is out of range"):
        envs.step(np.array([0, 4, 0]))
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="integers"):
        envs.step(np.zeros(3))
    disabled = priornav.PriorNavVectorEnv(2, "kitchen", stop=True, autoreset_mode="Disabled")
    disabled.reset(seed=0)
    disabled.step(np.array([4, 0]))
    with pytest.raises(priornav.ResetNeeded, match=r"\[0\]"):
        disabled.step(np.array([0, 0]))
    with pytest.raises(ValueError, match="num_envs"):
        priornav.PriorNavVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        priornav.PriorNavVectorEnv(2, autoreset_mode="Sometimes")


@pytest.mark.parametrize(
    "kwargs, listed",
    [
        ({"room": "garage"}, "kitchen, living_room, bedroom, bathroom"),
        ({"world": "v3"}, "v1, v2, anchor, anchor-spread, anchor-spread-bathroom"),
        ({"split": "training"}, "train, val, test"),
        ({"objects": "familiar"}, "known, novel"),
    ],
)
def test_unknown_names_are_value_errors_listing_the_valid_ones(kwargs, listed):
    with pytest.raises(ValueError, match=listed):
        priornav.PriorNavEnv(**kwargs)
    with pytest.raises(ValueError, match=listed):
        priornav.PriorNavVectorEnv(2, **kwargs)


def test_bad_names_in_the_protocol_and_priors_are_value_errors():
    with pytest.raises(ValueError, match="seen-known-any-start"):
        priornav.eval_episodes("kitchen", "seen-noval")
    with pytest.raises(ValueError, match="graph"):
        priornav.priors(graph="half")
    with pytest.raises(ValueError, match="logits of shape"):
        priornav.evaluate(lambda obs: np.zeros((1, 1)), "kitchen", settings="seen-known", episodes=1)
    with pytest.raises(ValueError, match="not all finite"):
        priornav.evaluate(lambda obs: np.full((len(obs["target"]), 4), np.nan), "kitchen", settings="seen-known", episodes=1)
    with pytest.raises(ZeroDivisionError):  # the policy's own exception comes through
        priornav.evaluate(lambda obs: 1 / 0, "kitchen", settings="seen-known", episodes=1)


def test_a_world_file_that_does_not_validate_gives_the_cli_message(tmp_path, learner_binary):
    world = priornav.world_definition("v2")
    world["num_rays"] = 0
    path = tmp_path / "bad-world.json"
    path.write_text(json.dumps(world))
    with pytest.raises(ValueError) as error:
        gym.make("priornav/Kitchen-v2", world_file=str(path))
    message = str(error.value)
    assert "num_rays must be in 1..=256, got 0" in message and str(path) in message
    cli = subprocess.run(
        [str(learner_binary), "eval-random", "--world-file", str(path), "--episodes", "1", "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
    )
    assert cli.returncode != 0 and message in cli.stderr, cli.stderr
    with pytest.raises(ValueError, match="cannot read world file"):
        priornav.PriorNavEnv(world_file=str(tmp_path / "missing.json"))
    (tmp_path / "not.json").write_text("{")
    with pytest.raises(ValueError, match="is not a world definition"):
        priornav.PriorNavEnv(world_file=str(tmp_path / "not.json"))


def test_a_world_file_of_a_preset_is_that_world(tmp_path):
    path = tmp_path / "anchor.json"
    path.write_text(json.dumps(priornav.world_definition("anchor")))
    from_file = priornav.PriorNavEnv("kitchen", world_file=str(path))
    preset = priornav.PriorNavEnv("kitchen", "anchor")
    a, b = from_file.reset(seed=3)[0], preset.reset(seed=3)[0]
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_a_rust_panic_is_a_runtime_error_and_the_interpreter_lives_on():
    for _ in range(2):
        with pytest.raises(RuntimeError, match="internal error in priornav"):
            _native._panic_for_tests()
    env = priornav.PriorNavEnv("kitchen")
    env.reset(seed=0)
    env.step(0)
