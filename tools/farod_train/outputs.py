"""Rank 0's end of a run: standardise, export, verify, and record provenance in --out."""
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys

import numpy as np
import torch

import dataset
import export
import model as M
from report import write_curve_png

REF_PER_CLASS, REF_RANDOM = 16, 16


def _launcher():
    """torchrun's own command line when it started us (its elastic agent is our parent), so
    command.txt can be re-run as it stands; None for a plain start."""
    if "TORCHELASTIC_RUN_ID" not in os.environ:
        return None
    try:
        with open(f"/proc/{os.getppid()}/cmdline", "rb") as f:
            return shlex.join(a.decode() for a in f.read().split(b"\0") if a)
    except OSError:
        return "torchrun (command line unavailable)"


def _git():
    try:
        head = subprocess.run(["git", "-C", os.path.dirname(__file__), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", os.path.dirname(__file__), "status", "--porcelain",
                                "--", "."], capture_output=True, text=True, timeout=10).stdout
        return (head + (" (tools/farod_train has uncommitted changes)" if dirty else "")) or "?"
    except (OSError, subprocess.SubprocessError):
        return "?"


def reference_windows(va, seed):
    """Up to 16 validation windows of each class (the first ones) and 16 uniformly random
    windows (label 255): realistic inputs and the full 0..255 range."""
    idx = []
    for c in range(len(dataset.CLASSES)):
        found = []
        for k, s in enumerate(va.shards):
            found += (np.flatnonzero(s.labels == c)[:REF_PER_CLASS - len(found)]
                      + va.offsets[k]).tolist()
            if len(found) >= REF_PER_CLASS:
                break
        idx += found
    w, lab = va.gather(np.array(idx, np.int64))
    rnd = np.random.default_rng(seed).integers(0, 256, (REF_RANDOM,) + w.shape[1:], np.uint8)
    return np.concatenate([w, rnd]), np.concatenate([lab, np.full(REF_RANDOM, 255)])


def write_all(args, ctx, net, tr, va, info):
    out = args.out
    os.makedirs(out, exist_ok=True)
    mu, sd = M.standardize_features(net, info["stats"])
    path = lambda name: os.path.join(out, name)  # noqa: E731
    model_path = export.export_onnx(net.features, path("model.onnx"))
    sha = export.sha256(model_path)
    size = os.path.getsize(model_path)

    ref_w, ref_lab = reference_windows(va, args.seed)
    with torch.no_grad():
        feat = net.features(M.to_input(ref_w))
        probs = torch.softmax(net.head(feat), 1).numpy()
    feat = feat.numpy()
    ratio, maxdiff = export.check_onnx(model_path, ref_w, feat)
    export.write_reference(path("reference.bin"), ref_w, ref_lab, feat, probs)

    best = info["best"]
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()
    export.write_defaults(net.head, path("farod_defaults.yaml"), sha, {
        "date": now, "best_epoch": best["epoch"], "val_error": f"{best['val_error']:.6f}",
        "val_balanced_error": f"{best['val_balanced_error']:.6f}",
        "train_windows": len(tr), "val_windows": len(va)})

    curve = {"epochs": info["curve"], "best_epoch": best["epoch"],
             "stopped_early": len(info["curve"]) < args.epochs,
             "classes": list(dataset.CLASSES)}
    with open(path("curve.json.tmp"), "w", encoding="utf-8") as f:
        rows = ",\n  ".join(json.dumps(r) for r in curve.pop("epochs"))
        f.write(json.dumps(curve)[:-1] + f', "epochs": [\n  {rows}\n]}}\n')
    os.replace(path("curve.json.tmp"), path("curve.json"))
    png = write_curve_png(info["curve"], best["epoch"], path("curve.png"),
                          f"FAR-OD feature CNN: {len(tr)} training / {len(va)} validation windows,"
                          f" best epoch {best['epoch']}")
    if png is None:
        ctx.log("warning: neither matplotlib nor PIL is installed; no curve.png")

    lines = [
        f"command: {shlex.join([sys.executable] + sys.argv)}",
        f"launcher: {_launcher() or 'none (single process)'}",
        f"cwd: {os.getcwd()}",
        f"date: {now}",
        f"host: {platform.node()}",
        f"versions: python {platform.python_version()}, torch {torch.__version__}, "
        f"numpy {np.__version__}",
        f"git: {_git()}",
        f"processes: {ctx.world} ({ctx.backend if ctx.distributed else 'no process group'}), "
        f"threads {args.threads} each, device {ctx.device}",
        "arguments: " + " ".join(f"{k}={v}" for k, v in sorted(vars(args).items())),
        f"train: {len(tr)} windows in {len(tr.shards)} shards, by class "
        f"{dict(zip(dataset.CLASSES, tr.counts.tolist()))}",
        f"val: {len(va)} windows in {len(va.shards)} shards, by class "
        f"{dict(zip(dataset.CLASSES, va.counts.tolist()))}",
        f"input normalisation (baked into model.onnx): mean BGR "
        f"{np.round(info['mean'], 4).tolist()}, std BGR {np.round(info['std'], 4).tolist()} "
        f"(from {len(info['stats'])} windows)",
        f"feature standardisation (baked): tanh sd min {sd.min():.4g} median "
        f"{np.median(sd):.4g} max {sd.max():.4g}",
        f"class weights: {dict(zip(dataset.CLASSES, np.round(info['class_w'], 5)))}",
        f"result: best epoch {best['epoch']} of {len(info['curve'])} run, val loss "
        f"{best['val_loss']:.5f}, val error {best['val_error']:.5f}, balanced "
        f"{best['val_balanced_error']:.5f}, per class {best['val_class_error']}",
        f"confusion (rows label, columns prediction; ground, obstacle, blocked): "
        f"{best['val_confusion']}",
        f"model: model.onnx sha256 {sha}, {size} bytes, {info['params']} parameters, opset "
        f"{export.OPSET}; ONNX re-run vs torch max |diff| {maxdiff:.3g} "
        f"({ratio:.3f} of tolerance)",
        f"throughput: {info['train_rate']:.0f} training windows/s (wall clock, all processes),"
        f" {np.median([e['train_windows_per_cpu_s'] for e in info['curve']]):.0f} per CPU "
        f"second of one process; {info['train_seconds']:.1f} s in training steps",
        "shards (role, directory, windows, ground/obstacle/blocked, sha256 of windows+labels, "
        "meta):",
    ]
    for role, ws in (("train", tr), ("val", va)):
        for s in ws.shards:
            lines.append(f"  {role} {s.dir} {len(s)} {'/'.join(map(str, s.counts.tolist()))} "
                         f"{s.digest()} {json.dumps(s.meta, sort_keys=True)}")
    with open(path("command.txt.tmp"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path("command.txt.tmp"), path("command.txt"))
    ctx.log(f"wrote {out}: model.onnx ({size} bytes, sha256 {sha[:12]}), farod_defaults.yaml, "
            f"reference.bin, curve.json, curve.png, command.txt; best epoch {best['epoch']}, "
            f"val error {100 * best['val_error']:.2f}%")
