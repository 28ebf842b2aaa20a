"""A small advantage actor-critic in NumPy, trained through priornav's vector
environment on the kitchens' known targets, then measured with the protocol
(``priornav.evaluate``) beside the random policy on the same episodes.

One file, read top to bottom (CleanRL's habit): arguments, the network (an MLP over
the frames, the detector readings and the target, with hand-written backward), the
rollout through ``PriorNavVectorEnv`` (next-step autoreset), n-step returns, the
actor-critic loss, Adam, and the evaluation. Needs only NumPy and the package::

    python sim/python/examples/actor_critic.py --frames 1000000 --out runs/py-a2c

writes ``curve.csv`` (frames, rolling success rate and SPL of the last 200 training
episodes), ``eval.json`` and ``eval-random.json`` (``learner table`` reads both).
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import time
from collections import deque

import numpy as np

import priornav


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--room", default="kitchen", help="room type to train and evaluate in")
    p.add_argument("--frames", type=int, default=1_000_000, help="environment steps to train for")
    p.add_argument("--envs", type=int, default=64, help="sub-environments of the vector environment")
    p.add_argument("--rollout", type=int, default=20, help="steps per environment per update (n of the n-step return)")
    p.add_argument("--hidden", type=int, default=256, help="width of the two hidden layers")
    p.add_argument("--lr", type=float, default=7e-4, help="Adam's learning rate")
    p.add_argument("--gamma", type=float, default=0.99, help="discount")
    p.add_argument("--entropy", type=float, default=0.01, help="entropy bonus coefficient")
    p.add_argument("--value", type=float, default=0.5, help="value loss coefficient")
    p.add_argument("--clip", type=float, default=40.0, help="global gradient-norm clip")
    p.add_argument("--seed", type=int, default=1, help="seed of the weights and the environments")
    p.add_argument("--threads", type=int, default=1, help="threads stepping the environments")
    p.add_argument("--eval-episodes", type=int, default=250, help="episodes per scene per setting (the protocol's 250)")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/py-a2c"), help="output directory")
    return p.parse_args()


# -- The network: x -> relu(W1 x) -> relu(W2 h1) -> (logits, value) ----------------------


def features(obs: dict[str, np.ndarray], num_categories: int = 53) -> np.ndarray:
    """[B, F]: the frames, the detector scores and their geometry, the target one-hot."""
    b = obs["target"].shape[0]
    one_hot = np.zeros((b, num_categories), np.float32)
    one_hot[np.arange(b), obs["target"]] = 1.0
    return np.concatenate(
        [obs["visual"].reshape(b, -1), obs["scores"], obs["detector_geometry"].reshape(b, -1), one_hot],
        axis=1,
    )


class ActorCritic:
    """Two ReLU layers, a policy head and a value head; parameters in a dict."""

    def __init__(self, inputs: int, hidden: int, actions: int, rng: np.random.Generator):
        def layer(n_in, n_out, scale):
            return (rng.standard_normal((n_in, n_out)) * scale / np.sqrt(n_in)).astype(np.float32)

        self.p = {
            "w1": layer(inputs, hidden, np.sqrt(2)),
            "b1": np.zeros(hidden, np.float32),
            "w2": layer(hidden, hidden, np.sqrt(2)),
            "b2": np.zeros(hidden, np.float32),
            "wp": layer(hidden, actions, 0.01),
            "bp": np.zeros(actions, np.float32),
            "wv": layer(hidden, 1, 1.0),
            "bv": np.zeros(1, np.float32),
        }

    def forward(self, x: np.ndarray):
        p = self.p
        h1 = np.maximum(x @ p["w1"] + p["b1"], 0.0)
        h2 = np.maximum(h1 @ p["w2"] + p["b2"], 0.0)
        logits = h2 @ p["wp"] + p["bp"]
        value = (h2 @ p["wv"] + p["bv"])[:, 0]
        return logits, value, (x, h1, h2)

    def backward(self, cache, d_logits: np.ndarray, d_value: np.ndarray) -> dict[str, np.ndarray]:
        p = self.p
        x, h1, h2 = cache
        g = {"wp": h2.T @ d_logits, "bp": d_logits.sum(0), "wv": h2.T @ d_value[:, None], "bv": d_value.sum(keepdims=True)}
        d_h2 = (d_logits @ p["wp"].T + d_value[:, None] @ p["wv"].T) * (h2 > 0)
        g["w2"], g["b2"] = h1.T @ d_h2, d_h2.sum(0)
        d_h1 = (d_h2 @ p["w2"].T) * (h1 > 0)
        g["w1"], g["b1"] = x.T @ d_h1, d_h1.sum(0)
        return g


def softmax(logits: np.ndarray) -> np.ndarray:
    z = np.exp(logits - logits.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


class Adam:
    def __init__(self, params: dict[str, np.ndarray], lr: float, betas=(0.9, 0.999), eps=1e-8):
        self.lr, self.b1, self.b2, self.eps, self.t = lr, betas[0], betas[1], eps, 0
        self.m = {k: np.zeros_like(v) for k, v in params.items()}
        self.v = {k: np.zeros_like(v) for k, v in params.items()}

    def step(self, params, grads, lr):
        self.t += 1
        for k in params:
            self.m[k] = self.b1 * self.m[k] + (1 - self.b1) * grads[k]
            self.v[k] = self.b2 * self.v[k] + (1 - self.b2) * grads[k] ** 2
            m_hat = self.m[k] / (1 - self.b1**self.t)
            v_hat = self.v[k] / (1 - self.b2**self.t)
            params[k] -= lr * m_hat / (np.sqrt(v_hat) + self.eps)


def main() -> None:
    args = parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    envs = priornav.PriorNavVectorEnv(
        args.envs, args.room, split="train", objects="known", num_threads=args.threads
    )
    num_actions = envs.single_action_space.n
    obs, _ = envs.reset(seed=args.seed)
    x = features(obs)
    net = ActorCritic(x.shape[1], args.hidden, num_actions, rng)
    optim = Adam(net.p, args.lr)
    # Derived sizes, once.
    batch = args.envs * args.rollout
    updates = args.frames // batch

    recent = deque(maxlen=200)  # (success, spl) of the last finished training episodes
    curve = open(args.out / "curve.csv", "w", newline="")
    writer = csv.writer(curve)
    writer.writerow(["frames", "episodes", "success_rate", "spl", "frames_per_s"])
    # Next-step autoreset: the step after an episode's end is its reset, whose
    # transition is not the agent's (its action is ignored): masked out of the loss.
    after_end = np.zeros(args.envs, dtype=bool)
    start, episodes = time.time(), 0
    for update in range(1, updates + 1):
        # -- Rollout: [T][N] -----------------------------------------------------------
        xs, actions, rewards, dones, valid = [], [], [], [], []
        for _ in range(args.rollout):
            logits, _, _ = net.forward(x)
            probs = softmax(logits)
            a = (probs.cumsum(axis=1) > rng.random((args.envs, 1))).argmax(axis=1)
            obs, r, terminated, truncated, infos = envs.step(a)
            xs.append(x)
            actions.append(a)
            rewards.append(r.astype(np.float32))
            dones.append(terminated | truncated)
            valid.append(~after_end)
            if "spl" in infos:
                for i in np.flatnonzero(infos["_spl"]):
                    recent.append((bool(infos["success"][i]), float(infos["spl"][i])))
                    episodes += 1
            after_end = terminated | truncated
            x = features(obs)
        # -- n-step returns, bootstrapped from the value of the last state -------------
        _, bootstrap, _ = net.forward(x)
        returns = np.zeros((args.rollout, args.envs), np.float32)
        ret = bootstrap * ~after_end
        for t in reversed(range(args.rollout)):
            ret = rewards[t] + args.gamma * ret * ~dones[t]
            # A reset transition carries nothing over: its return restarts.
            ret = np.where(valid[t], ret, 0.0)
            returns[t] = ret
        b_x = np.concatenate(xs)
        b_a = np.concatenate(actions)
        b_ret = returns.reshape(-1)
        b_valid = np.concatenate(valid).astype(np.float32)
        n = max(b_valid.sum(), 1.0)
        # -- Actor-critic loss and its gradients w.r.t. logits and value ---------------
        logits, value, cache = net.forward(b_x)
        probs = softmax(logits)
        advantage = (b_ret - value) * b_valid
        one_hot = np.eye(num_actions, dtype=np.float32)[b_a]
        # Policy loss -mean(A log pi(a)): d/dlogits = -(onehot - pi) A / n.
        d_logits = -(one_hot - probs) * advantage[:, None] / n
        # Entropy bonus -c H: dH/dlogits = -pi (log pi + H).
        log_probs = np.log(probs + 1e-8)
        entropy = -(probs * log_probs).sum(axis=1)
        d_logits += args.entropy * probs * (log_probs + entropy[:, None]) * b_valid[:, None] / n
        # Value loss c/2 mean((R - V)^2).
        d_value = -args.value * advantage / n
        grads = net.backward(cache, d_logits.astype(np.float32), d_value.astype(np.float32))
        norm = np.sqrt(sum(float((g**2).sum()) for g in grads.values()))
        if norm > args.clip:
            grads = {k: g * (args.clip / norm) for k, g in grads.items()}
        lr = args.lr * (1 - (update - 1) / updates)  # linear decay, as the Rust trainer
        optim.step(net.p, grads, lr)

        frames = update * batch
        if update % 50 == 0 or update == updates:
            sr = np.mean([s for s, _ in recent]) if recent else 0.0
            spl = np.mean([s for _, s in recent]) if recent else 0.0
            fps = frames / (time.time() - start)
            writer.writerow([frames, episodes, f"{sr:.4f}", f"{spl:.4f}", f"{fps:.0f}"])
            curve.flush()
            print(f"frames {frames:>9,}  episodes {episodes:>6}  SR {100 * sr:5.1f}%  SPL {100 * spl:5.1f}%  {fps:,.0f} frames/s", flush=True)
    curve.close()
    np.savez(args.out / "weights.npz", **net.p)

    # -- Evaluation: the protocol's episodes, beside the random policy ---------------------
    def policy(obs):
        logits, _, _ = net.forward(features(obs))
        return logits

    for name, p in (("eval.json", policy), ("eval-random.json", "random")):
        report = priornav.evaluate(
            p, args.room, episodes=args.eval_episodes, method="NumPy A2C" if p is policy else None
        )
        priornav.save_report(report, args.out / name)
        print(f"\n{report['method']} ({name})\n{priornav.summary(report)}")


if __name__ == "__main__":
    main()
