"""FAR-OD training shards: discovery, validation, the split by shard, batch gathering.

A shard is one directory holding exactly these three files (README.md, "Data format"):
  windows.npy  uint8 [N, 11, 20, 3], C order, BGR: the 20x11 pyramid windows as cv::Mat CV_8UC3
  labels.npy   uint8 [N]: 0 ground, 1 obstacle, 2 blocked
  meta.json    {"world": ..., "seed": ..., "frames": ..., "source": ...}
numpy only (no torch), so the format checks run and are tested without the trainer.
"""
import hashlib
import json
import os

import numpy as np

WIN_H, WIN_W, WIN_C = 11, 20, 3
CLASSES = ("ground", "obstacle", "blocked")
SHARD_FILES = ("windows.npy", "labels.npy", "meta.json")
META_KEYS = ("world", "seed", "frames", "source")


class ShardError(ValueError):
    """A shard that does not follow the format; the message starts with the offending file."""


def _load_npy(path):
    try:
        # mmap: a dataset of millions of windows must not have to fit in RAM; allow_pickle=False:
        # an object array is not a shard and must never execute code on load.
        return np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as e:  # a truncated header, a pickle, not an .npy at all
        raise ShardError(f"{path}: not a readable .npy file ({type(e).__name__}: {e})") from None


class Shard:
    """One validated shard; windows and labels are read-only memory maps."""

    def __init__(self, directory):
        self.dir = os.path.abspath(directory)
        for f in SHARD_FILES:
            if not os.path.isfile(os.path.join(self.dir, f)):
                raise ShardError(f"{os.path.join(self.dir, f)}: missing (a shard needs "
                                 f"{', '.join(SHARD_FILES)})")
        wpath, lpath, mpath = (os.path.join(self.dir, f) for f in SHARD_FILES)
        w = _load_npy(wpath)
        if w.dtype != np.uint8:
            raise ShardError(f"{wpath}: dtype {w.dtype}, expected uint8")
        if w.ndim != 4 or w.shape[1:] != (WIN_H, WIN_W, WIN_C):
            raise ShardError(f"{wpath}: shape {tuple(w.shape)}, expected [N, {WIN_H}, {WIN_W}, "
                             f"{WIN_C}] (N windows, 11 rows, 20 columns, BGR)")
        if not w.flags.c_contiguous:
            raise ShardError(f"{wpath}: Fortran order, expected C order")
        if w.shape[0] == 0:
            raise ShardError(f"{wpath}: 0 windows (write no shard for a log without labels)")
        lab = _load_npy(lpath)
        if lab.dtype != np.uint8:
            raise ShardError(f"{lpath}: dtype {lab.dtype}, expected uint8")
        if lab.ndim != 1:
            raise ShardError(f"{lpath}: shape {tuple(lab.shape)}, expected [N]")
        if lab.shape[0] != w.shape[0]:
            raise ShardError(f"{lpath}: {lab.shape[0]} labels but windows.npy has "
                             f"{w.shape[0]} windows")
        bad = np.flatnonzero(lab >= len(CLASSES))
        if bad.size:
            raise ShardError(f"{lpath}: label {int(lab[bad[0]])} at index {int(bad[0])} is out "
                             f"of range (0 ground, 1 obstacle, 2 blocked; {bad.size} bad)")
        try:
            with open(mpath, encoding="utf-8") as f:
                meta = json.load(f)
        except (OSError, ValueError) as e:
            raise ShardError(f"{mpath}: not valid JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ShardError(f"{mpath}: expected a JSON object, got {type(meta).__name__}")
        missing = [k for k in META_KEYS if k not in meta]
        if missing:
            raise ShardError(f"{mpath}: missing key(s) {', '.join(missing)} (needs "
                             f"{', '.join(META_KEYS)})")
        frames = meta["frames"]
        if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
            raise ShardError(f"{mpath}: 'frames' must be an integer >= 1, got {frames!r}")
        self.windows, self.labels, self.meta = w, lab, meta
        self.counts = np.bincount(lab, minlength=len(CLASSES)).astype(np.int64)

    def __len__(self):
        return int(self.windows.shape[0])

    def digest(self):
        """sha256 of windows.npy and labels.npy, for the provenance record."""
        h = hashlib.sha256()
        for f in SHARD_FILES[:2]:
            with open(os.path.join(self.dir, f), "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        return h.hexdigest()


def find_shards(roots):
    """Every shard directory under the given paths (recursively), sorted, each once.

    A directory holding any of the three shard files is a shard and must hold all three; a
    root with no shard under it is an error (a typo must not train on less data silently)."""
    found = []
    for root in roots:
        if not os.path.isdir(root):
            raise ShardError(f"{root}: not a directory")
        here = []
        for d, subdirs, files in os.walk(root):
            subdirs.sort()
            if any(f in files for f in SHARD_FILES):
                here.append(os.path.realpath(d))
        if not here:
            raise ShardError(f"{root}: no shard (no directory with {SHARD_FILES[0]}) under it")
        found.extend(here)
    return sorted(set(found))


def load_shards(roots):
    return [Shard(d) for d in find_shards(roots)]


def split_by_shard(shards, val_fraction, seed):
    """(train, val) lists of shards. Whole shards go to validation, never single windows:
    neighbouring windows of one frame overlap by 3/4 and would leak into the held-out error.
    Shards are shuffled with `seed` and taken into validation until it holds >= val_fraction of
    the windows, leaving at least one shard for training."""
    if len(shards) < 2:
        raise ShardError(f"{len(shards)} shard(s) found: the split by shard needs at least 2 "
                         "(or give --val-data)")
    order = np.random.default_rng(seed).permutation(len(shards))
    total = sum(len(s) for s in shards)
    val, taken = [], 0
    for i in order[:-1]:
        if taken >= val_fraction * total:
            break
        val.append(shards[i])
        taken += len(shards[i])
    train = [s for s in shards if s not in val]
    return train, sorted(val, key=lambda s: s.dir)


class Windows:
    """The concatenation of several shards, indexed 0..N-1 without copying them into RAM."""

    def __init__(self, shards):
        self.shards = list(shards)
        self.offsets = np.cumsum([0] + [len(s) for s in self.shards])
        self.counts = sum((s.counts for s in self.shards), np.zeros(len(CLASSES), np.int64))

    def __len__(self):
        return int(self.offsets[-1])

    def gather(self, idx):
        """(windows uint8 [B, 11, 20, 3], labels int64 [B]) for the global indices idx, in order."""
        idx = np.asarray(idx, dtype=np.int64)
        which = np.searchsorted(self.offsets, idx, side="right") - 1
        w = np.empty((idx.size, WIN_H, WIN_W, WIN_C), np.uint8)
        lab = np.empty(idx.size, np.int64)
        for k in np.unique(which):
            sel = np.flatnonzero(which == k)
            local = idx[sel] - self.offsets[k]
            w[sel] = self.shards[k].windows[local]
            lab[sel] = self.shards[k].labels[local]
        return w, lab

    def subsample(self, n, seed):
        """Up to n windows drawn without replacement (all of them when there are fewer), sorted:
        what the normalisation constants are computed from."""
        if len(self) <= n:
            idx = np.arange(len(self))
        else:
            idx = np.sort(np.random.default_rng(seed).choice(len(self), n, replace=False))
        return self.gather(idx)[0]


def channel_stats(windows_u8):
    """Per-channel (B, G, R) mean and standard deviation of raw 0..255 values."""
    x = windows_u8.reshape(-1, WIN_C).astype(np.float64)
    return x.mean(axis=0), np.maximum(x.std(axis=0), 1.0)  # a flat channel must not blow up
