"""The training loop of farod_train (README.md, "Model" and "Distributed")."""
import copy
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch.nn.parallel import DistributedDataParallel as DDP
from torch.utils.data.distributed import DistributedSampler

import dataset
import model as M
from report import Progress


def evaluate(model, data, class_w, ctx, batch=1024):
    """Validation metrics over `data`, each rank taking a contiguous slice, summed over ranks:
    the same numbers on every rank, so early stopping decides alike everywhere."""
    mine = np.array_split(np.arange(len(data)), ctx.world)[ctx.rank]
    conf = np.zeros((3, 3))
    wl = ws = 0.0
    model.eval()
    with torch.no_grad():
        for i in range(0, mine.size, batch):
            w, y = data.gather(mine[i:i + batch])
            y = torch.from_numpy(y)
            logits = model(M.to_input(w).to(ctx.device)).cpu()
            cw = class_w[y]
            wl += float((F.cross_entropy(logits, y, reduction="none") * cw).sum())
            ws += float(cw.sum())
            np.add.at(conf, (y.numpy(), logits.argmax(1).numpy()), 1)
    model.train()
    s = ctx.sum([wl, ws] + conf.ravel().tolist())
    conf = np.array(s[2:]).reshape(3, 3)
    n_c = conf.sum(1)
    per_class = [float(1 - conf[c, c] / n_c[c]) if n_c[c] else None for c in range(3)]
    present = [e for e in per_class if e is not None]
    return {"val_loss": s[0] / s[1], "val_error": float(1 - np.trace(conf) / conf.sum()),
            "val_balanced_error": float(np.mean(present)), "val_class_error": per_class,
            "val_confusion": conf.astype(int).tolist()}


def train(args, ctx, tr, va):
    """The training loop; returns the feature net + head at the best epoch (on the CPU, in eval
    mode) and what outputs.write_all records."""
    if args.batch_size % ctx.world:
        raise ValueError(f"--batch-size {args.batch_size} is not divisible by the "
                         f"{ctx.world} processes")
    local_b = args.batch_size // ctx.world
    stats = tr.subsample(args.stats_windows, args.seed)
    mean, std = dataset.channel_stats(stats)
    # Weights n / (3 n_c): every class weighs the same in the loss, as in the firmware's ring
    # buffer that holds equally many samples of each class, so the head's biases (the defaults
    # the online classifier decays towards) carry no prior of this dataset's label mix.
    class_w = torch.tensor(len(tr) / (3.0 * tr.counts), dtype=torch.float32)

    torch.manual_seed(args.seed)
    net = M.Trainer()
    M.set_input_normalization(net.features, mean, std)
    net.to(ctx.device)
    if ctx.distributed:
        model = DDP(net, device_ids=[ctx.device.index] if ctx.device.type == "cuda" else None)
    else:
        model = net
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    # The sampler takes the same seeded permutation whatever the number of processes; rank r
    # takes every world-th index, so batch k of all ranks together is exactly batch k of one
    # process: the 2-process run computes the same steps as the single one.
    sampler = DistributedSampler(tr, num_replicas=ctx.world, rank=ctx.rank, shuffle=True,
                                 seed=args.seed, drop_last=True)
    n_batches = len(sampler) // local_b
    if n_batches == 0:
        raise ValueError(f"{len(tr)} training windows are fewer than one batch of "
                         f"{args.batch_size}")
    cw_dev = class_w.to(ctx.device)
    prog = Progress(args.epochs, n_batches, ctx.is_main, every=args.progress_every)
    curve, best, best_state, train_s = [], None, None, 0.0
    for epoch in range(1, args.epochs + 1):
        sampler.set_epoch(epoch)
        idx = np.fromiter(iter(sampler), dtype=np.int64)
        # Augmentation drawn per window index, not per process: identical for any world size.
        rng = np.random.default_rng([args.seed, epoch])
        flip = rng.random(len(tr)) < (0.0 if args.no_mirror else 0.5)
        gain = rng.uniform(1 - args.brightness, 1 + args.brightness, len(tr)).astype(np.float32)
        t0, c0 = time.perf_counter(), time.process_time()
        wl = ws = 0.0
        for b in range(n_batches):
            ids = idx[b * local_b:(b + 1) * local_b]
            w, y = tr.gather(ids)
            f = flip[ids]
            w[f] = w[f][:, :, ::-1]
            x = (M.to_input(w) * torch.from_numpy(gain[ids]).view(-1, 1, 1, 1)).clamp_(0, 255)
            y = torch.from_numpy(y).to(ctx.device)
            per = F.cross_entropy(model(x.to(ctx.device)), y, reduction="none") * cw_dev[y]
            loss = per.sum() / local_b  # DDP averages over ranks: the global batch's mean
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            wl += float(per.detach().sum())
            ws += float(cw_dev[y].sum())
            prog.update(epoch, b + 1, wl / ws, local_b * ctx.world)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        train_s += dt
        s = ctx.sum([wl, ws])
        t1 = time.perf_counter()
        row = {"epoch": epoch, "train_loss": s[0] / s[1]}
        row.update(evaluate(net, va, class_w, ctx))
        # per CPU second too: on a shared machine the wall-clock rate measures the neighbours
        row.update(train_seconds=dt, train_cpu_seconds=dc, val_seconds=time.perf_counter() - t1,
                   train_windows_per_s=n_batches * args.batch_size / dt,
                   train_windows_per_cpu_s=n_batches * local_b / dc)
        curve.append(row)
        if best is None or row["val_loss"] < best["val_loss"]:
            best, best_state = row, copy.deepcopy(net.state_dict())
        ctx.log(f"epoch {epoch}: train loss {row['train_loss']:.4f} val loss "
                f"{row['val_loss']:.4f} val error {100 * row['val_error']:.2f}% (balanced "
                f"{100 * row['val_balanced_error']:.2f}%){' *' if best is row else ''}")
        if args.patience and epoch - best["epoch"] >= args.patience:
            ctx.log(f"early stop: no lower validation loss for {args.patience} epochs")
            break
    net.load_state_dict(best_state)
    net.cpu().eval()
    info = {"mean": mean, "std": std, "class_w": class_w.tolist(), "best": best,
            "curve": curve, "train_seconds": train_s, "params": M.n_params(net.features),
            "train_rate": prog.rate(), "stats": stats}
    return net, info
