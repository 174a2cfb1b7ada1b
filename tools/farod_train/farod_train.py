#!/usr/bin/python3
"""Offline trainer of FAR-OD's feature CNN (Hadsell et al. sec. 5.2). See README.md.

  /usr/bin/python3 tools/farod_train/farod_train.py --data DIR... --out OUT [options]
  /usr/bin/torchrun --nnodes=1 --nproc_per_node=2 --rdzv_backend=c10d \
      --rdzv_endpoint=127.0.0.1:PORT --rdzv_id=ID --redirects 2 --tee 2 --log_dir LOGS \
      tools/farod_train/farod_train.py --data DIR... --out OUT [options]
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no __pycache__ in the source tree

import dataset  # noqa: E402  (numpy only: format errors are reported before torch loads)


def parse_args(argv):
    p = argparse.ArgumentParser(prog="farod_train", description=__doc__.split("\n")[0])
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="shard directories or folders holding them (searched recursively)")
    p.add_argument("--val-data", nargs="+", metavar="DIR",
                   help="validation shards; default: whole shards of --data (--val-fraction)")
    p.add_argument("--val-fraction", type=float, default=0.2,
                   help="share of the windows held out, in whole shards (default 0.2)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite an existing OUT/model.onnx")
    p.add_argument("--epochs", type=int, default=30, help="maximum number of epochs (30)")
    p.add_argument("--patience", type=int, default=5,
                   help="stop after this many epochs without a lower validation loss; "
                        "0 = always run --epochs (default 5)")
    p.add_argument("--batch-size", type=int, default=256,
                   help="global batch, split evenly over the processes (256)")
    p.add_argument("--lr", type=float, default=1e-3, help="AdamW learning rate (1e-3)")
    p.add_argument("--weight-decay", type=float, default=1e-4, help="AdamW weight decay (1e-4)")
    p.add_argument("--no-mirror", action="store_true", help="no random left-right mirroring")
    p.add_argument("--brightness", type=float, default=0.2,
                   help="random gain in [1-b, 1+b] per window (0.2; 0 = off)")
    p.add_argument("--seed", type=int, default=0, help="seed of split, init, order, augmentation")
    p.add_argument("--threads", type=int, default=1, help="torch threads per process (1)")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--stats-windows", type=int, default=200000,
                   help="training windows sampled for the normalisation constants (200000)")
    p.add_argument("--progress-every", type=float, default=10.0,
                   help="seconds between progress lines when stderr is not a terminal (10)")
    a = p.parse_args(argv)
    checks = [(a.epochs >= 1, "--epochs must be >= 1"),
              (a.patience >= 0, "--patience must be >= 0"),
              (a.batch_size >= 1, "--batch-size must be >= 1"),
              (0.0 < a.val_fraction < 1.0, "--val-fraction must be in (0, 1)"),
              (a.lr > 0.0, "--lr must be > 0"), (a.weight_decay >= 0.0, "--weight-decay >= 0"),
              (0.0 <= a.brightness < 1.0, "--brightness must be in [0, 1)"),
              (a.threads >= 1, "--threads must be >= 1"),
              (a.stats_windows >= 1, "--stats-windows must be >= 1")]
    for ok, msg in checks:
        if not ok:
            p.error(msg)
    return a


def load_data(args, log):
    shards = dataset.load_shards(args.data)
    if args.val_data:
        val = dataset.load_shards(args.val_data)
        both = {s.dir for s in shards} & {s.dir for s in val}
        if both:
            raise dataset.ShardError(f"{sorted(both)[0]}: in both --data and --val-data")
        train = shards
    else:
        train, val = dataset.split_by_shard(shards, args.val_fraction, args.seed)
    tr, va = dataset.Windows(train), dataset.Windows(val)
    for c, name in enumerate(dataset.CLASSES):
        if tr.counts[c] == 0:
            raise dataset.ShardError(f"the training shards hold no '{name}' windows: its default "
                                     "parameters could not be learned")
        if va.counts[c] == 0:
            log(f"warning: the validation shards hold no '{name}' windows")
    return tr, va


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rank = int(os.environ.get("RANK", 0))
    tag = f"rank {rank} of {os.environ['WORLD_SIZE']}: " if "WORLD_SIZE" in os.environ else ""

    def log(msg):
        if rank == 0:
            print(msg, file=sys.stderr, flush=True)

    ctx = None
    try:
        out_model = os.path.join(args.out, "model.onnx")
        if rank == 0 and os.path.exists(out_model) and not args.force:
            raise ValueError(f"{out_model} exists (--force to overwrite)")
        # Shards before torch: a bad file is reported in a second, not after the imports.
        tr, va = load_data(args, log)
        log(f"data: {len(tr)} training windows in {len(tr.shards)} shards "
            f"{dict(zip(dataset.CLASSES, tr.counts.tolist()))}, {len(va)} validation "
            f"windows in {len(va.shards)} shards")
        import torch
        torch.set_num_threads(args.threads)
        torch.set_num_interop_threads(1)
        from distributed import Context
        ctx = Context(args.device)
        log(f"{ctx.world} process(es) ({ctx.backend if ctx.distributed else 'no process group'})"
            f", {args.threads} thread(s) each, device {ctx.device}")
        import training
        net, info = training.train(args, ctx, tr, va)
        if ctx.is_main:
            import outputs
            outputs.write_all(args, ctx, net, tr, va, info)
        else:
            print(f"{tag}done; outputs are written by rank 0 only", file=sys.stderr, flush=True)
        ctx.barrier()
        return 0
    except (dataset.ShardError, RuntimeError, ValueError) as e:
        print(f"farod_train: {tag}error: {e}", file=sys.stderr)
        return 2
    finally:
        if ctx is not None:
            ctx.close()


if __name__ == "__main__":
    sys.exit(main())
