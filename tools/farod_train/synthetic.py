#!/usr/bin/python3
"""FOR TESTS ONLY: writes shards of synthetic windows in the trainer's format.

  /usr/bin/python3 tools/farod_train/synthetic.py OUT [--shards 5] [--windows 400] [--seed 0]

Three classes a small CNN can learn but a colour threshold alone gets partly wrong (each shard
has its own lighting, each window its own brightness):
  0 ground    textured green-brown grass with a soft vertical gradient
  1 obstacle  ground below, a tall grey blob standing on it (its foot near the middle row)
  2 blocked   a dark occluder covering most of the window, a little ground at one side
Labels are unbalanced like stereo labels (about 70 / 20 / 10 %), and 3 % of them are redrawn at
random (label noise, as stereo gives). Nothing here resembles real
camera data; a model trained on it is for exercising the trainer, never for a robot.
"""
import argparse
import json
import os

import numpy as np

H, W = 11, 20
MIX = (0.7, 0.2, 0.1)
NOISE = 0.03


def _ground(rng, n, light):
    base = np.array([45.0, 115.0, 80.0]) * light  # BGR
    rows = np.linspace(0.85, 1.15, H)[None, :, None, None]
    tex = rng.normal(0.0, 22.0, (n, H, W, 1)) + rng.normal(0.0, 8.0, (n, H, W, 3))
    return base * rows + tex


def windows(rng, labels, light):
    n = labels.size
    out = _ground(rng, n, light)
    bright = rng.uniform(0.6, 1.4, (n, 1, 1, 1))
    cols = np.arange(W)[None, :]
    rows = np.arange(H)[:, None]
    for i in range(n):
        if labels[i] == 1:
            width = rng.integers(3, 10)
            left = rng.integers(0, W - width + 1)
            foot = rng.integers(4, 8)
            blob = (cols >= left) & (cols < left + width) & (rows <= foot)
            # grey with a random tint, sometimes close to the grass in brightness
            grey = rng.uniform(70, 170) * light * rng.uniform(0.85, 1.15, 3)
            out[i][blob] = grey + rng.normal(0.0, 14.0, (int(blob.sum()), 1))
        elif labels[i] == 2:
            cover = rng.integers(12, W + 1)
            left = rng.integers(0, W - cover + 1)
            occ = (cols >= left) & (cols < left + cover) & (rows >= rng.integers(0, 3))
            dark = rng.uniform(15, 70) * light
            out[i][occ] = dark + rng.normal(0.0, 8.0, (int(occ.sum()), 3))
        elif rng.random() < 0.3:
            # distractors on the ground: a small grey stone or a shadow, neither an obstacle
            r0, c0 = rng.integers(7, H - 1), rng.integers(0, W - 3)
            out[i][r0:r0 + 2, c0:c0 + 3] = rng.uniform(60, 150) * light
    return np.clip(out * bright, 0, 255).round().astype(np.uint8)


def write_shard(directory, n, seed):
    rng = np.random.default_rng(seed)
    labels = rng.choice(3, size=n, p=MIX).astype(np.uint8)
    drawn = labels.copy()
    # 3 % label noise, as stereo labels have: the validation error cannot reach 0
    noisy = rng.random(n) < NOISE
    labels[noisy] = rng.integers(0, 3, int(noisy.sum()))
    light = rng.uniform(0.75, 1.25)
    os.makedirs(directory, exist_ok=True)
    np.save(os.path.join(directory, "windows.npy"), windows(rng, drawn, light))
    np.save(os.path.join(directory, "labels.npy"), labels)
    with open(os.path.join(directory, "meta.json"), "w", encoding="utf-8") as f:
        json.dump({"world": "synthetic", "seed": seed, "frames": max(1, n // 50),
                   "source": "tools/farod_train/synthetic.py (tests only)"}, f)


def write_dataset(root, shards=5, per_shard=400, seed=0):
    dirs = [os.path.join(root, f"shard_{k:03d}") for k in range(shards)]
    for k, d in enumerate(dirs):
        write_shard(d, per_shard, seed * 1000 + k)
    return dirs


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("--shards", type=int, default=5)
    p.add_argument("--windows", type=int, default=400, help="windows per shard")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    for d in write_dataset(a.out, a.shards, a.windows, a.seed):
        print(d)
