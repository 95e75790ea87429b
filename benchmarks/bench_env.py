"""The environments' speed: environment-steps per second of the batch form against the
single PettingZoo environment stepped in a loop, on the paper preset.

    python benchmarks/bench_env.py [--repeats 5] [--n-envs 256] [--seconds 1.0] [--networked]

Pinned to one core. An environment-step is one step of one environment, all its UAVs.
Each figure is the median of ``--repeats`` timings, alternating the forms so both see
the same machine: the batch form (``BatchEnv(n_envs)``, an ``(n_envs, N)`` action array
per step) and ``parallel_env()`` stepped one episode after another with a dict of
actions. Both play uniformly random viable moves drawn from the observation's mask, and
the timing includes drawing them and every reset; each timing runs whole episodes for at
least ``--seconds``. The bound is 20,000 environment-steps per second for the batch.
``--networked`` adds the batch under a radio (``comm_range=4``: per-UAV maps).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import one_core  # noqa: E402  (before numpy: one thread)

import numpy as np  # noqa: E402

from sim_bridge import env as search_env  # noqa: E402

BOUND = 20_000  # environment-steps per second, batch form, paper preset, one core


def batch_rate(batch: search_env.BatchEnv, seconds: float, rng: np.random.Generator) -> float:
    """Environment-steps per second of whole batches of episodes."""
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        obs, _ = batch.reset()
        while not batch.done:
            mask = obs["action_mask"]
            obs, *_ = batch.step((mask * rng.random(mask.shape)).argmax(axis=-1))
            steps += batch.n_envs
    return steps / (time.perf_counter() - t0)


def parallel_rate(par: search_env.SearchParallelEnv, seconds: float,
                  rng: np.random.Generator) -> float:
    """Environment-steps per second of whole episodes of one environment."""
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        obs, _ = par.reset()
        while par.agents:
            actions = {a: int((obs[a]["action_mask"] * rng.random(3)).argmax())
                       for a in par.agents}
            obs, *_ = par.step(actions)
            steps += 1
    return steps / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n-envs", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--networked", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    one_core.pin()
    rng = np.random.default_rng(0)
    forms = {"batch": (search_env.BatchEnv(n_envs=args.n_envs), batch_rate),
             "parallel": (search_env.parallel_env(), parallel_rate)}
    labels = {"batch": f"BatchEnv(n_envs={args.n_envs})", "parallel": "parallel_env() in a loop"}
    if args.networked:
        forms["networked"] = (search_env.BatchEnv(n_envs=args.n_envs, comm_range=4), batch_rate)
        labels["networked"] = f"BatchEnv(n_envs={args.n_envs}, comm_range=4)"
    for env, _ in forms.values():
        env.reset(seed=0)  # tables built once, as in any process
    rates: dict[str, list[float]] = {name: [] for name in forms}
    for _ in range(args.repeats):
        for name, (env, rate) in forms.items():
            rates[name].append(rate(env, args.seconds, rng))
    med = {name: statistics.median(v) for name, v in rates.items()}
    ratio = med["batch"] / med["parallel"]
    for name, label in labels.items():
        runs = ", ".join(f"{r:,.0f}" for r in rates[name])
        print(f"{label}: {med[name]:,.0f} env-steps/s (median of {args.repeats}; {runs})")
    verdict = "meets" if med["batch"] >= BOUND else "misses"
    print(f"ratio batch / parallel: {ratio:.1f}x; the batch {verdict} the bound of {BOUND:,}/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": platform.platform(), "python": sys.version.split()[0],
                       "n_envs": args.n_envs, "env_steps_per_s": med, "ratio": ratio}, f,
                      indent=2)
    return 0 if med["batch"] >= BOUND else 1


if __name__ == "__main__":
    sys.exit(main())
