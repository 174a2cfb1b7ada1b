"""Writing the shipped artefacts: model.onnx, farod_defaults.yaml, reference.bin.

Formats are defined in README.md ("Outputs"); the constants here are the single source of them.
Every file is written to NAME.tmp and renamed, so an interrupted run leaves no half file that
the firmware could load.
"""
import hashlib
import os
import struct

import numpy as np
import torch

import onnx_lite
from dataset import CLASSES
from model import FEATURES, IN_C, IN_H, IN_W, to_input

OPSET = 11  # OpenCV 4.6's dnn was checked with 11 and 13; 11 is the older, widest-supported
INPUT_NAME, OUTPUT_NAME = "bgr", "features"
DEFAULTS_FORMAT = "nearfar-farod-defaults-1"
REF_MAGIC, REF_VERSION = b"FARODREF", 1
MAX_MODEL_BYTES = 2 * 1024 * 1024


def _replace(tmp, path):
    os.replace(tmp, path)
    return path


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def export_onnx(net, path):
    """The feature net alone, batch dimension dynamic ("N"): OpenCV 4.6 runs any batch size
    through it (the firmware's ~500 windows a frame in one forward)."""
    net.eval()
    tmp = path + ".tmp"
    torch.onnx.export(net, torch.zeros(1, IN_C, IN_H, IN_W), tmp, opset_version=OPSET,
                      input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                      dynamic_axes={INPUT_NAME: {0: "N"}, OUTPUT_NAME: {0: "N"}},
                      do_constant_folding=True)
    size = os.path.getsize(tmp)
    if size >= MAX_MODEL_BYTES:
        os.remove(tmp)
        raise RuntimeError(f"{path}: {size} bytes, the limit is {MAX_MODEL_BYTES}")
    return _replace(tmp, path)


def check_onnx(path, windows_u8, expected):
    """Runs the written file (not the torch module) with onnx_lite on windows_u8 and compares
    with the torch features `expected`. Returns the largest |difference| relative to the
    tolerance, which is 2e-5 * max(1, feature scale) per feature: float32 rounding of the tanh
    output (~1e-6) times the standardisation's amplification. Raises on any mismatch."""
    m = onnx_lite.Model.load(path)
    (iname, idims), (oname, odims) = m.inputs[0], m.outputs[0]
    if m.opset != OPSET:
        raise RuntimeError(f"{path}: opset {m.opset}, expected {OPSET}")
    if idims[1:] != [IN_C, IN_H, IN_W] or odims[1:] != [FEATURES] or idims[0] != odims[0]:
        raise RuntimeError(f"{path}: declared {iname}{idims} -> {oname}{odims}, expected "
                           f"[N, {IN_C}, {IN_H}, {IN_W}] -> [N, {FEATURES}]")
    got = m.run(to_input(windows_u8).numpy())
    scale = np.abs(m.init.get("standardize.scale", np.ones(FEATURES)))
    ratio = np.abs(got - expected) / (2e-5 * np.maximum(1.0, scale))
    if not ratio.max() <= 1.0:
        i, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        raise RuntimeError(f"{path}: window {i} feature {j}: ONNX {got[i, j]:.7g} vs torch "
                           f"{expected[i, j]:.7g}, beyond tolerance")
    return float(ratio.max()), float(np.abs(got - expected).max())


def _row(values):
    # %.9g round-trips every float32 exactly.
    return "[" + ", ".join(f"{float(v):.9g}" for v in values) + "]"


def write_defaults(head, path, model_sha256, provenance):
    """farod_defaults.yaml: the head's 3 x (240 + 1) weights, rows ground, obstacle, blocked,
    each 240 weights then the bias; p = softmax(W [x; 1]) as nav/farod/online_classifier.hpp."""
    w = head.weight.detach().double().numpy()
    b = head.bias.detach().double().numpy()
    lines = [
        "# FAR-OD online classifier defaults, written by tools/farod_train (README.md there).",
        "# Class c's logit is weights.c[0:240] . features + weights.c[240]; p = softmax(logits).",
        "# Valid only with the model.onnx whose sha256 is model_sha256.",
        f"format: {DEFAULTS_FORMAT}",
        f"model_sha256: {model_sha256}",
        f"features: {FEATURES}",
        f"classes: [{', '.join(CLASSES)}]",
        "weights:",
    ]
    for c, name in enumerate(CLASSES):
        lines.append(f"  {name}: {_row(np.append(w[c], b[c]).astype(np.float32))}")
    lines.append("provenance:  # informational")
    for k, v in provenance.items():
        lines.append(f"  {k}: {v}")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return _replace(tmp, path)


def read_defaults(path):
    """(3 x 241 float32 array, model_sha256) from a farod_defaults.yaml this module wrote."""
    rows, sha = {}, None
    with open(path, encoding="utf-8") as f:
        for line in f:
            key, _, val = line.strip().partition(":")
            if key == "model_sha256":
                sha = val.strip()
            elif key in CLASSES and val.strip().startswith("["):
                rows[key] = np.array([float(t) for t in val.strip()[1:-1].split(",")], np.float32)
    return np.stack([rows[c] for c in CLASSES]), sha


def write_reference(path, windows_u8, labels, features, probs):
    """reference.bin, little-endian:
      char[8] "FARODREF"; uint32 version = 1, n, height = 11, width = 20, channels = 3,
      features = 240, classes = 3                                       (36 bytes)
      uint8   windows[n][11][20][3]   HWC BGR, each a cv::Mat CV_8UC3 11 x 20
      float32 features[n][240]        torch's output for those windows as raw 0..255 floats
      float32 probs[n][3]             softmax of the defaults on those features
      uint8   labels[n]               0..2, or 255 for a synthetic window without a label"""
    n = len(windows_u8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(REF_MAGIC + struct.pack("<7I", REF_VERSION, n, IN_H, IN_W, IN_C, FEATURES,
                                        len(CLASSES)))
        f.write(np.ascontiguousarray(windows_u8, np.uint8).tobytes())
        f.write(np.ascontiguousarray(features, "<f4").tobytes())
        f.write(np.ascontiguousarray(probs, "<f4").tobytes())
        f.write(np.ascontiguousarray(labels, np.uint8).tobytes())
    return _replace(tmp, path)


def read_reference(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != REF_MAGIC:
        raise ValueError(f"{path}: not a reference file")
    _, n, h, w, c, d, k = struct.unpack_from("<7I", data, 8)
    p = 36
    win = np.frombuffer(data, np.uint8, n * h * w * c, p).reshape(n, h, w, c)
    p += win.nbytes
    feat = np.frombuffer(data, "<f4", n * d, p).reshape(n, d)
    p += feat.nbytes
    probs = np.frombuffer(data, "<f4", n * k, p).reshape(n, k)
    p += probs.nbytes
    labels = np.frombuffer(data, np.uint8, n, p)
    if p + n != len(data):
        raise ValueError(f"{path}: {len(data)} bytes, expected {p + n}")
    return win, feat, probs, labels
