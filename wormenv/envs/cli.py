"""``wormenv play``: run a scripted gait or a trained policy in an env (registered by wormenv.cli).

    wormenv play --env MeanFieldTangle-v0 --gamma 2 --episodes 10
    wormenv play --env WormTangle-v0 --gamma 0.1 --episodes 1 --gif tangle.gif --set n_worms=4
    wormenv play --env MeanFieldTangle-v0 --policy runs/<run folder>
"""
from __future__ import annotations

import argparse


def parse_assignment(item: str) -> tuple[str, object]:
    """``"key=value"`` as (key, value), the value read as YAML (``--set`` of play and train.ppo)."""
    import yaml

    if "=" not in item:
        raise ValueError(f"--set takes key=value, got {item!r}")
    key, value = item.split("=", 1)
    return key, yaml.safe_load(value)


def _kwargs(items) -> dict:
    return dict(parse_assignment(item) for item in items)


def _play(args) -> int:
    import gymnasium as gym
    import numpy as np

    import wormenv  # noqa: F401  (registers the ids)

    if args.env not in ("MeanFieldTangle-v0", "WormTangle-v0", "WormUntangle-v0"):
        raise ValueError(f"env must be MeanFieldTangle-v0, WormTangle-v0 or WormUntangle-v0, "
                         f"got {args.env!r}")
    if args.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {args.episodes}")
    kwargs = _kwargs(args.set)
    worm_env = args.env != "MeanFieldTangle-v0"
    if worm_env and args.gamma is not None and "gamma" not in kwargs:
        kwargs["gamma"] = args.gamma          # the scripted worms run the same gait
    render = "rgb_array" if args.gif else None
    env = gym.make(args.env, render_mode=render, **kwargs)
    if args.policy:
        from agents import load_policy
        policy = load_policy(args.policy)
        name = f"policy {args.policy}"
    else:
        from agents import ChiralityGait
        gamma = args.gamma
        if gamma is None:     # the env's own gait: its gamma kwarg or the preset's
            gamma = env.unwrapped.world.params.drive.gamma if worm_env else 2.0
        policy = ChiralityGait.for_env(env, gamma)
        name = f"gait gamma = {gamma:g}"
    keys = ("winding_count", "total_contact_link", "tangled_fraction", "success", "unstable")
    frames, returns = [], []
    for episode in range(args.episodes):
        seed = args.seed + episode
        obs, info = env.reset(seed=seed)
        policy.reset(seed)
        total, done, steps = 0.0, False, 0
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            steps += 1
            done = terminated or truncated
            if args.gif and episode == 0 and steps % args.every == 0:
                frames.append(env.render())
        returns.append(total)
        scores = "  ".join(f"{k} {info[k]:.3g}" if not isinstance(info[k], bool) else
                           f"{k} {info[k]}" for k in keys if k in info)
        print(f"{args.env} {name} seed {seed}: return {total:.3f} in {steps} steps  {scores}")
    if args.episodes > 1:
        print(f"mean return {np.mean(returns):.3f} +- "
              f"{np.std(returns, ddof=1) / np.sqrt(len(returns)):.3f} over {len(returns)} episodes")
    env.close()
    if args.gif:
        import imageio.v3 as iio
        iio.imwrite(args.gif, np.stack(frames), duration=1000 / 20, loop=0)
        print(f"wrote {args.gif} ({len(frames)} frames of the first episode)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("play", help="run a scripted gait or a trained policy in an env",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="MeanFieldTangle-v0")
    p.add_argument("--gamma", type=float, default=None,
                   help="chirality number of the gait (default 2 in MeanFieldTangle-v0; in the "
                        "worm envs it is also given to the scripted worms, default theirs)")
    p.add_argument("--policy", help="a run folder or model.zip from train.ppo (instead of a gait)")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0, help="first episode's seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="an env argument, e.g. --set n_worms=4")
    p.add_argument("--gif", help="write the first episode as an animated gif")
    p.add_argument("--every", type=int, default=1, help="record every n-th step in the gif")
    p.set_defaults(func=_play)
