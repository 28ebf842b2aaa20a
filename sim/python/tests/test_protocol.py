"""The protocol from Python against `learner eval-random` (the same episodes, the
same records), and the priors."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import priornav

EPISODES = 6  # per scene: 30 per setting, 240 per report


def learner_random(learner_binary, tmp_path, room, stop, world="v2"):
    out = tmp_path / f"random-{room}-{stop}-{world}.json"
    command = [
        str(learner_binary),
        "eval-random",
        "--room",
        room,
        "--world",
        world,
        "--episodes",
        str(EPISODES),
        "--out",
        str(out),
    ] + (["--stop"] if stop else [])
    subprocess.run(command, check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


@pytest.mark.parametrize(
    "room, stop, world",
    [("kitchen", False, "v2"), ("bathroom", True, "v2"), ("bathroom", False, "anchor-spread-bathroom")],
)
def test_the_random_policy_gives_learner_eval_randoms_records(learner_binary, tmp_path, room, stop, world):
    expected = learner_random(learner_binary, tmp_path, room, stop, world)
    report = priornav.evaluate("random", room, world=world, stop=stop, episodes=EPISODES)
    for key in ("room", "method", "with_stop", "eval_seed", "action_seed", "world_seed", "seed"):
        assert report[key] == expected[key], key
    assert len(report["settings"]) == len(expected["settings"]) == 8
    for ours, theirs in zip(report["settings"], expected["settings"]):
        assert ours["setting"] == theirs["setting"]
        for field in ("success", "actions", "shortest", "target", "scene_index"):
            assert ours["records"][field] == theirs["records"][field], (ours["setting"], field)
        # eval.json records the start poses too (where this build of learner does).
        for field in ("start_x", "start_y", "start_heading"):
            if field in theirs["records"]:
                assert ours["records"][field] == theirs["records"][field], field
        for metric in ("episodes", "success_rate", "spl", "mean_length", "mean_shortest"):
            assert ours[metric] == pytest.approx(theirs[metric], abs=1e-12), metric


def test_eval_episodes_are_the_reports_episodes(learner_binary, tmp_path):
    expected = learner_random(learner_binary, tmp_path, "bedroom", False)
    for entry, setting in zip(expected["settings"], priornav.SETTINGS):
        episodes = priornav.eval_episodes("bedroom", setting, episodes=EPISODES)
        assert [e.scene_index for e in episodes] == entry["records"]["scene_index"]
        assert [e.target for e in episodes] == entry["records"]["target"]
        if "start_x" in entry["records"]:
            assert [e.x for e in episodes] == entry["records"]["start_x"]
            assert "".join(str(e.heading) for e in episodes) == entry["records"]["start_heading"]


def test_eval_episodes_are_fixed_by_their_seed_and_run_in_the_protocols_scenes():
    seen = priornav.eval_episodes("kitchen", "seen-known", episodes=3)
    assert seen == priornav.eval_episodes("kitchen", "seen-known", episodes=3)
    assert seen != priornav.eval_episodes("kitchen", "seen-known", episodes=3, eval_seed=7)
    assert sorted({e.scene_index for e in seen}) == [1, 5, 9, 13, 17]
    unseen = priornav.eval_episodes("kitchen", "unseen-novel", episodes=3)
    assert {e.scene_index for e in unseen} <= set(range(26, 31))
    assert {e.target for e in unseen} <= set(priornav.priors().novel["kitchen"])
    assert {e.scene_index for e in priornav.eval_episodes("kitchen", "validation-known", episodes=1)} == set(range(21, 26))


def test_a_policy_returning_actions_or_logits_is_evaluated_and_its_starts_reset():
    calls = []

    def always_left(obs, first):
        calls.append(first.copy())
        assert set(obs) == {"visual", "scores", "detector_geometry", "target", "target_vector"}
        return np.full(obs["target"].shape, 2)

    report = priornav.evaluate(always_left, "kitchen", settings=["unseen-known"], episodes=2, batch=4, episode_starts=True)
    (result,) = report["settings"]
    assert result["episodes"] == 10 and result["success_rate"] == 0.0
    assert result["records"]["actions"] == [100] * 10
    assert calls[0].all() and not calls[1].any() and sum(c.sum() for c in calls) == 10
    confident = priornav.evaluate(
        lambda obs: np.tile(np.array([0.0, 0.0, 50.0, 0.0]), (len(obs["target"]), 1)),
        "kitchen",
        settings="unseen-known",
        episodes=2,
    )
    assert confident["settings"][0]["records"] == result["records"]


def test_priors_are_the_models_constants():
    p = priornav.priors()
    assert len(p.categories) == 53 and p.categories == priornav.CATEGORIES
    assert p.adjacency.shape == p.adjacency_normalized.shape == (53, 53)
    np.testing.assert_array_equal(p.adjacency, p.adjacency.T)
    assert len(p.edges) == int(p.adjacency.sum()) // 2 > 0
    degree = p.adjacency.sum(axis=1) + 1
    expected = (p.adjacency + np.eye(53)) / np.sqrt(np.outer(degree, degree))
    np.testing.assert_allclose(p.adjacency_normalized, expected, rtol=1e-6)
    assert p.word_vectors.shape == (53, 50)
    env_obs, _ = priornav.PriorNavEnv("kitchen").reset(seed=0)
    np.testing.assert_array_equal(env_obs["target_vector"], p.word_vectors[env_obs["target"]])
    with_detector = p.detector_index >= 0
    assert with_detector.sum() == 26 and len(p.detector_classes) == 30
    mug = p.index("Mug")
    assert p.detector_classes[p.detector_index[mug]] == "Mug"
    assert np.all(priornav.priors("anchor").detector_index == np.arange(53))
    assert priornav.priors(graph="identity").edges == ()
    assert len(priornav.priors(graph="drop-edges:0.5").edges) < len(p.edges)
