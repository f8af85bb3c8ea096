"""`drow-train`: train a DROW network from a config; checkpoints and history to a folder."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from drow_detect.train_config import default_train_config_path, load_train_config
from drow_detect.training import train
from drow_detect.outputs import check_output_folder
from drow_detect.yaml_config import ConfigError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="drow-train", description=__doc__)
    p.add_argument("--config", type=Path, default=default_train_config_path(),
                   help="training config YAML (default: config/train.yaml)")
    p.add_argument("--out", type=Path, required=True,
                   help="folder for last.pt, best.pt, train_state.pt and history.json")
    p.add_argument("--resume", action="store_true", help="continue from OUT/train_state.pt")
    p.add_argument("--epochs", type=int, help="override the config's number of epochs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_train_config(args.config)
        if args.epochs is not None:
            cfg = cfg.model_copy(update={"epochs": args.epochs})
        check_output_folder(args.out, [args.config, *cfg.train_data, *cfg.val_data,
                                       cfg.init_weights, *cfg.real.files, *cfg.real.val_files])
        history = train(cfg, args.out, resume=args.resume, progress=not args.quiet)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        print(f"drow-train: error: {exc}", file=sys.stderr)
        return 2
    last = history[-1]["val"] if history else {}
    print(f"drow-train: {len(history)} epochs; last val loss {last.get('loss', float('nan')):.4f}; "
          f"checkpoints in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
