#!/usr/bin/python3
"""Tests of tools/farod_train on a synthetic dataset (synthetic.py).

  /usr/bin/python3 tools/farod_train/test_farod_train.py     exit 0 pass, 1 fail, 77 skip
  /usr/bin/python3 -m unittest discover -s tools/farod_train -p 'test_*.py'

Exit 77 (ctest's SKIP) when this interpreter cannot import torch, or when everything that ran
passed but some test had to skip: never a silent pass.
"""
import importlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
TRAINER = os.path.join(HERE, "farod_train.py")

try:
    importlib.import_module("torch")
    HAVE_TORCH, WHY_NO_TORCH = True, ""
except ImportError as e:
    HAVE_TORCH, WHY_NO_TORCH = False, f"{sys.executable} cannot import torch ({e})"
if not HAVE_TORCH and __name__ == "__main__":
    print(f"SKIP: {WHY_NO_TORCH}")  # e.g. a pyenv python3 without Debian's dist-packages
    sys.exit(77)

import numpy as np  # noqa: E402  (python3-torch depends on python3-numpy)

import dataset  # noqa: E402
import synthetic  # noqa: E402

# 4 shards x 300 windows: 3 train (900 windows), 1 validation; 6 epochs of 15 batches of 60.
ARGS = ["--epochs", "6", "--patience", "0", "--batch-size", "60", "--seed", "7",
        "--val-fraction", "0.2", "--progress-every", "0"]
ARTEFACTS = {"model.onnx", "farod_defaults.yaml", "reference.bin", "curve.json", "curve.png",
             "command.txt"}
TMP = None
DATA = None


def setUpModule():
    global TMP, DATA
    TMP = tempfile.mkdtemp(prefix="farod_train_test_")
    DATA = os.path.join(TMP, "data")
    synthetic.write_dataset(DATA, shards=4, per_shard=300, seed=3)


def tearDownModule():
    shutil.rmtree(TMP, ignore_errors=True)


def run_trainer(out, extra=(), data=None):
    cmd = [sys.executable, TRAINER, "--data", data or DATA, "--out", out] + ARGS + list(extra)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def copy_shard(name):
    src = os.path.join(DATA, "shard_000")
    dst = os.path.join(TMP, "bad", name)
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    return dst


class ShardFormat(unittest.TestCase):
    """numpy only: runs without torch."""

    def refused(self, name, mutate, file, reason):
        d = copy_shard(name)
        mutate(d)
        with self.assertRaises(dataset.ShardError) as cm:
            dataset.Shard(d)
        msg = str(cm.exception)
        self.assertIn(os.path.join(d, file), msg)
        self.assertRegex(msg, reason)

    def test_valid_shard_loads(self):
        s = dataset.Shard(os.path.join(DATA, "shard_000"))
        self.assertEqual(len(s), 300)
        self.assertEqual(int(s.counts.sum()), 300)
        self.assertTrue(all(s.counts > 0))

    def test_bad_shards_are_refused_naming_the_file(self):
        def save(f, arr):
            return lambda d: np.save(os.path.join(d, f), arr)

        def write(f, text):
            def w(d):
                with open(os.path.join(d, f), "w") as fh:
                    fh.write(text)
            return w

        w = np.zeros((300, 11, 20, 3), np.uint8)
        cases = [
            ("dtype", save("windows.npy", w.astype(np.float32)), "windows.npy", "dtype float32"),
            ("shape", save("windows.npy", np.zeros((300, 20, 11, 3), np.uint8)), "windows.npy",
             r"shape \(300, 20, 11, 3\)"),
            ("fortran", save("windows.npy", np.asfortranarray(w)), "windows.npy", "Fortran"),
            ("empty", save("windows.npy", w[:0]), "windows.npy", "0 windows"),
            ("garbage", write("windows.npy", "not numpy"), "windows.npy", "not a readable"),
            ("pickle", save("windows.npy", np.array([{}], dtype=object)), "windows.npy",
             "not a readable"),
            ("length", save("labels.npy", np.zeros(299, np.uint8)), "labels.npy",
             "299 labels but windows.npy has 300"),
            ("range", save("labels.npy", np.full(300, 3, np.uint8)), "labels.npy",
             "label 3 at index 0 is out of range"),
            ("ldtype", save("labels.npy", np.zeros(300, np.int64)), "labels.npy", "dtype int64"),
            ("lshape", save("labels.npy", np.zeros((300, 1), np.uint8)), "labels.npy", "shape"),
            ("nometa", lambda d: os.remove(os.path.join(d, "meta.json")), "meta.json", "missing"),
            ("badjson", write("meta.json", "{"), "meta.json", "not valid JSON"),
            ("metakey", write("meta.json", '{"world": 1, "seed": 2, "frames": 3}'), "meta.json",
             "missing key.*source"),
            ("frames", write("meta.json", '{"world": 1, "seed": 2, "frames": 0, "source": 4}'),
             "meta.json", "frames"),
        ]
        for name, mutate, file, reason in cases:
            with self.subTest(name):
                self.refused(name, mutate, file, reason)

    def test_npy_written_by_the_readme_recipe_loads(self):
        # the bytes README.md tells the firmware's C++ writer to produce
        def npy(shape, data):
            dims = ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "")
            header = f"{{'descr': '|u1', 'fortran_order': False, 'shape': ({dims}), }}"
            header += " " * (63 - (10 + len(header)) % 64) + "\n"
            self.assertEqual((10 + len(header)) % 64, 0)
            return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + data

        d = os.path.join(TMP, "handwritten")
        os.makedirs(d, exist_ok=True)
        win = np.arange(5 * 11 * 20 * 3, dtype=np.uint32).astype(np.uint8).reshape(5, 11, 20, 3)
        lab = np.array([0, 1, 2, 1, 0], np.uint8)
        with open(os.path.join(d, "windows.npy"), "wb") as f:
            f.write(npy(win.shape, win.tobytes()))
        with open(os.path.join(d, "labels.npy"), "wb") as f:
            f.write(npy(lab.shape, lab.tobytes()))
        with open(os.path.join(d, "meta.json"), "w") as f:
            json.dump({"world": "w.yaml", "seed": 1, "frames": 2, "source": "log"}, f)
        s = dataset.Shard(d)
        np.testing.assert_array_equal(s.windows, win)
        np.testing.assert_array_equal(s.labels, lab)
        self.assertEqual(s.counts.tolist(), [2, 2, 1])

    def test_trainer_refuses_a_bad_shard_before_training(self):
        d = copy_shard("cli_range")
        lab = np.load(os.path.join(d, "labels.npy"))
        lab[17] = 9
        np.save(os.path.join(d, "labels.npy"), lab)
        root = os.path.join(TMP, "mixed")
        shutil.copytree(DATA, os.path.join(root, "good"), dirs_exist_ok=True)
        shutil.copytree(d, os.path.join(root, "bad", "one"), dirs_exist_ok=True)
        out = os.path.join(TMP, "out_bad")
        r = run_trainer(out, data=root)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(os.path.join(root, "bad", "one", "labels.npy"), r.stderr)
        self.assertIn("label 9 at index 17 is out of range", r.stderr)
        self.assertFalse(os.path.exists(out))

    def test_shards_are_found_recursively_and_a_root_without_one_fails(self):
        found = dataset.find_shards([TMP + "/data"])
        self.assertEqual(len(found), 4)
        empty = os.path.join(TMP, "empty", "a", "b")
        os.makedirs(empty, exist_ok=True)
        with self.assertRaisesRegex(dataset.ShardError, "no shard"):
            dataset.find_shards([os.path.join(TMP, "empty")])

    def test_split_is_by_whole_shard_and_seeded(self):
        shards = dataset.load_shards([DATA])
        tr, va = dataset.split_by_shard(shards, 0.2, seed=7)
        self.assertEqual(len(va), 1)
        self.assertEqual({s.dir for s in tr} | {s.dir for s in va}, {s.dir for s in shards})
        self.assertFalse({s.dir for s in tr} & {s.dir for s in va})
        again = dataset.split_by_shard(shards, 0.2, seed=7)[1]
        self.assertEqual([s.dir for s in va], [s.dir for s in again])
        picks = {dataset.split_by_shard(shards, 0.2, seed=k)[1][0].dir for k in range(12)}
        self.assertGreater(len(picks), 1)  # the seed does choose
        _, half = dataset.split_by_shard(shards, 0.5, seed=7)
        self.assertEqual(len(half), 2)


@unittest.skipUnless(HAVE_TORCH, WHY_NO_TORCH)
class Training(unittest.TestCase):
    """One single-process run (A), its repeat with the same seed (B), one 2-process torchrun
    run (C); every test reads their outputs."""

    @classmethod
    def setUpClass(cls):
        cls.a, cls.b = os.path.join(TMP, "run_a"), os.path.join(TMP, "run_b")
        cls.ra = run_trainer(cls.a)
        cls.rb = run_trainer(cls.b)

    def ok(self, r):
        self.assertEqual(r.returncode, 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}")

    def curve(self, out):
        with open(os.path.join(out, "curve.json")) as f:
            return json.load(f)

    def test_outputs_are_written(self):
        self.ok(self.ra)
        self.assertEqual(set(os.listdir(self.a)), ARTEFACTS)  # and no *.tmp left behind

    def test_training_reduces_the_validation_error_far_below_chance(self):
        self.ok(self.ra)
        c = self.curve(self.a)
        self.assertEqual([e["epoch"] for e in c["epochs"]], [1, 2, 3, 4, 5, 6])
        best = c["epochs"][c["best_epoch"] - 1]
        # chance: 2/3 guessing, 0.27 always "ground"; label noise alone costs ~2 %
        self.assertLess(best["val_error"], 0.12)
        self.assertLess(best["val_balanced_error"], 0.2)
        self.assertLess(c["epochs"][-1]["train_loss"], 0.5 * c["epochs"][0]["train_loss"])

    def test_onnx_declares_n_3_11_20_to_n_240_and_is_small(self):
        import onnx_lite
        self.ok(self.ra)
        path = os.path.join(self.a, "model.onnx")
        self.assertLess(os.path.getsize(path), 2 * 1024 * 1024)
        m = onnx_lite.Model.load(path)
        self.assertEqual(m.opset, 11)
        self.assertEqual(m.inputs, [("bgr", ["N", 3, 11, 20])])
        self.assertEqual(m.outputs, [("features", ["N", 240])])
        self.assertTrue({n[0] for n in m.nodes} <= set(onnx_lite.OPS))
        # OpenCV 4.6 forwards a Mul by a [1,3,1,1] constant for batch 1 and then fails every
        # other batch size; [3,1,1] works (README.md, "OpenCV 4.6").
        consts = [m.init[i].shape for op, ins, _, _ in m.nodes if op in ("Mul", "Add")
                  for i in ins if i in m.init]
        self.assertIn((3, 1, 1), consts)
        self.assertFalse([s for s in consts if len(s) == 4])
        try:
            import onnx
        except ImportError:
            return  # the structural checks above do not need it
        onnx.checker.check_model(onnx.load(path))

    def test_onnx_file_computes_the_reference_features(self):
        import export
        import onnx_lite
        self.ok(self.ra)
        win, feat, probs, labels = export.read_reference(os.path.join(self.a, "reference.bin"))
        self.assertEqual(win.shape[1:], (11, 20, 3))
        self.assertEqual(set(labels.tolist()), {0, 1, 2, 255})
        x = win.transpose(0, 3, 1, 2).astype(np.float64)  # raw 0..255 BGR, as the firmware
        got = onnx_lite.Model.load(os.path.join(self.a, "model.onnx")).run(x)
        np.testing.assert_allclose(got, feat, atol=1e-4, rtol=1e-4)
        w, sha = export.read_defaults(os.path.join(self.a, "farod_defaults.yaml"))
        self.assertEqual(w.shape, (3, 241))
        self.assertEqual(sha, export.sha256(os.path.join(self.a, "model.onnx")))
        logits = feat.astype(np.float64) @ w[:, :240].T + w[:, 240]
        p = np.exp(logits - logits.max(1, keepdims=True))
        np.testing.assert_allclose(p / p.sum(1, keepdims=True), probs, atol=1e-5)
        known = labels != 255
        self.assertGreater(np.mean(p[known].argmax(1) == labels[known]), 0.85)

    def test_features_have_unit_scale_on_training_windows(self):
        import model
        import onnx_lite
        self.ok(self.ra)
        tr = dataset.Windows(dataset.load_shards([DATA]))
        w = tr.subsample(300, 1)
        f = onnx_lite.Model.load(os.path.join(self.a, "model.onnx")).run(
            model.to_input(w).numpy())
        self.assertLess(np.median(np.abs(f.mean(0))), 0.3)
        self.assertTrue(0.6 < np.median(f.std(0)) < 1.4, np.median(f.std(0)))

    def test_provenance_curve_and_progress(self):
        self.ok(self.ra)
        with open(os.path.join(self.a, "command.txt")) as f:
            text = f.read()
        self.assertIn(f"command: {sys.executable} {TRAINER} --data {DATA}", text)
        self.assertIn("processes: 1 (no process group)", text)
        self.assertEqual(len(re.findall(r"^  (train|val) .* [0-9a-f]{64} \{", text, re.M)), 4)
        with open(os.path.join(self.a, "curve.png"), "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        err = self.ra.stderr
        self.assertNotIn("\r", err)  # a pipe gets lines, not redraws
        self.assertRegex(err, r"epoch 6/6 batch 15/15 loss [0-9.]+ [0-9]+ win/s ETA 0:00:00")

    def test_same_seed_same_model(self):
        self.ok(self.ra)
        self.ok(self.rb)
        with open(os.path.join(self.a, "model.onnx"), "rb") as fa, \
                open(os.path.join(self.b, "model.onnx"), "rb") as fb:
            self.assertEqual(fa.read(), fb.read())
        strip = lambda c: [{k: v for k, v in e.items() if "second" not in k and "_per_" not in k}
                           for e in c["epochs"]]  # noqa: E731
        self.assertEqual(strip(self.curve(self.a)), strip(self.curve(self.b)))

    def test_existing_model_is_not_overwritten(self):
        self.ok(self.ra)
        r = run_trainer(self.a)
        self.assertEqual(r.returncode, 2)
        self.assertIn("exists (--force to overwrite)", r.stderr)

    def test_two_processes_compute_the_single_process_training(self):
        self.ok(self.ra)
        launcher = os.path.join(os.path.dirname(sys.executable), "torchrun")
        launch = [launcher] if os.path.exists(launcher) else [sys.executable, "-m",
                                                                "torch.distributed.run"]
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        out, logs = os.path.join(TMP, "run_c"), os.path.join(TMP, "logs_c")
        # --redirects/--tee 2 (stderr): torch 1.13's Std flags lose 0 and 3 on Python 3.11.
        cmd = launch + ["--nnodes=1", "--nproc_per_node=2", "--rdzv_backend=c10d",
                        f"--rdzv_endpoint=127.0.0.1:{port}", "--rdzv_id=farod_train_test",
                        "--redirects", "2", "--tee", "2", "--log_dir", logs,
                        "--monitor_interval", "0.5", TRAINER, "--data", DATA, "--out", out] + ARGS
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        self.ok(r)
        self.assertEqual(set(os.listdir(out)), ARTEFACTS)
        rank_logs = {}
        for d, _, files in os.walk(logs):
            if "stderr.log" in files:
                with open(os.path.join(d, "stderr.log")) as f:
                    rank_logs[os.path.basename(d)] = f.read()
        self.assertEqual(set(rank_logs), {"0", "1"})
        self.assertIn("wrote", rank_logs["0"])
        self.assertIn("rank 1 of 2: done; outputs are written by rank 0 only", rank_logs["1"])
        self.assertNotIn("wrote", rank_logs["1"])
        with open(os.path.join(out, "command.txt")) as f:
            self.assertIn("processes: 2 (gloo)", f.read())
        # Same batches, same initial weights, gradients averaged over the two half-batches:
        # the same steps up to float rounding (the all-reduce adds the halves in another
        # order). The first epoch agrees to ~1e-7; Adam and a non-convex loss amplify the
        # rounding about tenfold an epoch, hence the wider bound after it.
        one, two = self.curve(self.a)["epochs"], self.curve(out)["epochs"]
        self.assertEqual(len(one), len(two))
        for e1, e2 in zip(one, two):
            tol = 1e-5 if e1["epoch"] == 1 else 1e-2
            for k in ("train_loss", "val_loss"):
                self.assertLess(abs(e1[k] - e2[k]), tol * e1[k], (e1["epoch"], k))
            self.assertLessEqual(abs(e1["val_error"] - e2["val_error"]), 0.02)


def main():
    result = unittest.main(module=__name__, exit=False, verbosity=2).result
    if not result.wasSuccessful():
        return 1
    if result.skipped:
        print("SKIP: " + "; ".join(f"{t.id()}: {why}" for t, why in result.skipped))
        return 77
    return 0


if __name__ == "__main__":
    sys.exit(main())
