"""priornav from Python, timed: one environment against Gymnasium's CartPole-v1 in the
same run, and the vector environment (64 sub-environments) against the Rust
simulator's own step (``cargo bench -p sim --bench step``), whose figure the script
runs and reads itself unless ``--no-cargo``. Figures go into docs/PERFORMANCE.md
("Python"); no test asserts any of them.

    python sim/python/bench.py              # from the repository's root
    python sim/python/bench.py --seconds 5 --no-cargo
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import priornav


def steps_per_second(step, seconds: float) -> tuple[float, int]:
    """Calls ``step(i)`` for about ``seconds``; returns (calls/s, calls)."""
    calls, start = 0, time.perf_counter()
    deadline = start + seconds
    while True:
        for _ in range(1000):
            step(calls)
            calls += 1
        now = time.perf_counter()
        if now >= deadline:
            return calls / (now - start), calls


def single(env_id: str, seconds: float, unwrapped: bool, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    if unwrapped:
        env = env.unwrapped
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.action_space.n, size=1 << 16).tolist()

    def step(i):
        _, _, terminated, truncated, _ = env.step(actions[i & 0xFFFF])
        if terminated or truncated:
            env.reset()

    rate, _ = steps_per_second(step, seconds)
    return rate


def vector(num_envs: int, seconds: float, **kwargs) -> float:
    envs = priornav.PriorNavVectorEnv(num_envs, "kitchen", **kwargs)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 4, size=(256, num_envs), dtype=np.int64)
    rate, _ = steps_per_second(lambda i: envs.step(actions[i & 255]), seconds)
    return rate * num_envs


def rust_step_ns() -> float:
    """ns per step + observation of `cargo bench -p sim --bench step` (kitchen)."""
    out = subprocess.run(
        ["cargo", "bench", "-p", "sim", "--bench", "step", "--", "step_and_observe/kitchen"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    match = re.search(r"step_and_observe/kitchen\s+time:\s+\[\S+ \S+ (\S+) (\S+)", out)
    if not match:
        sys.exit(f"cannot read the criterion output:\n{out}")
    value, unit = float(match.group(1)), match.group(2)
    per_iter_ns = value * {"ns": 1, "µs": 1e3, "us": 1e3, "ms": 1e6}[unit]
    return per_iter_ns / 1000  # the bench steps 1000 times per iteration


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument("--no-cargo", action="store_true", help="skip the Rust bench")
    args = parser.parse_args()
    s = args.seconds
    print(f"priornav {priornav.__version__}, gymnasium {gym.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}")
    print("\n-- one environment, steps/s (random actions; reset at episode ends)")
    rows = [
        ("CartPole-v1, gymnasium.make (checker, order enforcing, time limit)", single("CartPole-v1", s, False)),
        ("priornav/Kitchen-v2, gymnasium.make (the same wrappers)", single("priornav/Kitchen-v2", s, False)),
        ("CartPole-v1, unwrapped", single("CartPole-v1", s, True)),
        ("priornav/Kitchen-v2, unwrapped", single("priornav/Kitchen-v2", s, True)),
    ]
    for name, rate in rows:
        print(f"  {name:<70} {rate:>10,.0f}")
    print(f"  priornav/CartPole ratio (make / unwrapped): {rows[1][1] / rows[0][1]:.2f} / {rows[3][1] / rows[2][1]:.2f}")
    floats = sum(int(np.prod(sp.shape)) for sp in gym.make("priornav/Kitchen-v2").observation_space.spaces.values())
    print(f"  (a priornav observation is {floats} numbers, CartPole's 4)")

    print("\n-- vector environment, 64 sub-environments, sub-environment steps/s")
    results = {}
    for label, kwargs in (
        ("copy=True (new arrays per step; the default)", {}),
        ("copy=False (the same arrays, overwritten)", {"copy": False}),
        ("copy=False, num_threads=2", {"copy": False, "num_threads": 2}),
    ):
        results[label] = vector(64, s, **kwargs)
        print(f"  {label:<50} {results[label]:>12,.0f}  ({1e9 / results[label]:.0f} ns per sub-environment step)")
    # Python's share: the same steps with no Python between them (VecEnv.step_many
    # runs K steps of the same code in one call, into the environment's own arrays),
    # interleaved with Python's steps in rounds so that a change in the machine's
    # load falls on both alike.
    print("\n-- Python's share of a vector step (64 sub-environments), interleaved rounds")
    rust_ns = 0.0
    for label, kwargs in (("copy=True", {}), ("copy=False", {"copy": False})):
        envs = priornav.PriorNavVectorEnv(64, "kitchen", **kwargs)
        envs.reset(seed=0)
        actions = np.random.default_rng(0).integers(0, 4, size=(500, 64), dtype=np.int64)
        python_s = rust_s = 0.0
        rounds = 0
        deadline = time.perf_counter() + 2 * s
        while time.perf_counter() < deadline:
            start = time.perf_counter()
            for row in actions:
                envs.step(row)
            python_s += time.perf_counter() - start
            rust_s += envs._native.step_many(actions)
            rounds += 1
        steps = rounds * len(actions)
        share = max(python_s - rust_s, 0.0) / python_s
        rust_ns = 1e9 * rust_s / (steps * 64)
        print(
            f"  {label:<11} from Python {1e6 * python_s / steps:6.1f} us per step, in Rust alone"
            f" {1e6 * rust_s / steps:6.1f} us: Python's share {100 * share:4.1f}%"
        )
    if not args.no_cargo:
        rust = rust_step_ns()
        print(f"\n-- cargo bench -p sim --bench step (one env, step + write_observation, kitchen scene 1): {rust:.0f} ns per step")
        print(f"  a sub-environment's step in the vector environment, in Rust alone: {rust_ns:.0f} ns, {rust_ns / rust:.1f}x that"
              " (64 environments over 20 scenes read their frames from memory the bench's one environment keeps in cache)")


if __name__ == "__main__":
    main()
