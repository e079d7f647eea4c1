"""Write a trained model of ``train.ppo`` as weights only: ``policy.pth``, ``config.json`` and
``vecnormalize.npz`` (no pickle anywhere), the form ``agents/pretrained/`` ships.

    python -m train.export runs/mf_tangle_s0 agents/pretrained/meanfield_tangle
    python -m train.export runs/wt/checkpoints/ppo_500000_steps.zip out/worm_tangle

``policy.pth`` is the model zip's own ``policy.pth`` entry byte for byte (read back with
``torch.load(weights_only=True)`` before it is written), ``config.json`` the run's, and the
normaliser the one saved with that model (a checkpoint's own, else the run's), when the run
normalised observations. ``agents.load_policy(out)`` loads the folder.
"""
from __future__ import annotations

import argparse
import shutil
import zipfile
from pathlib import Path

from agents.trained import (CONFIG_FILE, NORMALIZER_FILE, WEIGHTS_FILE, _find_config,
                            _normalizer_path, load_policy, read_normalizer, read_policy_weights)


def export_weights(model, out) -> Path:
    """Write ``model`` (a run folder or a model zip in one) into the folder ``out``."""
    model = Path(model)
    model_path = model / "model.zip" if model.is_dir() else model
    if not model_path.is_file():
        raise ValueError(f"model must name a run folder holding model.zip or a model zip, "
                         f"got {str(model)!r}")
    config_path = _find_config(model_path)
    if config_path is None:
        raise ValueError(f"model {model_path} has no {CONFIG_FILE} of a train.ppo run beside it")
    read_policy_weights(model_path)             # refuses anything but tensors and primitives
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(model_path) as archive:
        (out / WEIGHTS_FILE).write_bytes(archive.read(WEIGHTS_FILE))
    shutil.copyfile(config_path, out / CONFIG_FILE)
    norm = _normalizer_path(model_path, config_path.parent)
    if norm is not None:
        read_normalizer(norm)                   # plain arrays only (allow_pickle=False)
        shutil.copyfile(norm, out / NORMALIZER_FILE)
    elif (out / NORMALIZER_FILE).exists():
        (out / NORMALIZER_FILE).unlink()          # a stale one would be applied on load
    load_policy(out)                            # the folder loads as it will be shipped
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="run folder of train.ppo, or a model zip in one")
    parser.add_argument("out", help="folder to write policy.pth, config.json, vecnormalize.npz")
    args = parser.parse_args(argv)
    out = export_weights(args.model, args.out)
    for p in sorted(out.iterdir()):
        print(f"{p}  {p.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
