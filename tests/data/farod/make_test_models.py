"""Test models for nav/farod/feature_net and onnx_graph_io (README.md here: how to run, formats).

Each model is tiny (a few KB to ~20 KB) and exported the way tools/farod_train/export.py exports
the real one: torch.onnx.export, opset 11, input "bgr" and output "features", batch dimension
dynamic ("N"), raw BGR 0..255 floats in, the normalisation inside the graph. The wrong ones are
each wrong in one way that nav/farod/feature_net.cpp must refuse. Deterministic: fixed seeds,
and torch's exporter writes the same bytes for the same module.
"""
import os
import struct
import sys

import numpy as np
import torch
import torch.nn as nn

OPSET = 11  # tools/farod_train/export.py's; OpenCV 4.6 was checked with 11 and 13
C, H, W, FEATURES = 3, 11, 20, 240
REF_WINDOWS = 32
HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "..", "..", "fuzz", "corpus", "fuzz_onnx")


class Affine(nn.Module):
    """x * scale + shift (Mul + Add), as the trainer's input normalisation and standardisation.
    A per-channel constant must be [C, 1, 1], not [1, C, 1, 1]: OpenCV 4.6 imports the latter as
    a Scale layer bound to batch 1 (its forward of 2 windows fails), which
    baked_batch_affine_1x3x1x1.onnx keeps as a test."""

    def __init__(self, scale, shift):
        super().__init__()
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))
        self.register_buffer("shift", torch.as_tensor(shift, dtype=torch.float32))

    def forward(self, x):
        return x * self.scale + self.shift


class TinyNet(nn.Module):
    """The trainer's FeatureNet in miniature: normalise, conv/relu/pool x2, flatten, linear, tanh,
    standardise. `pools` 2 for 11x20 (-> 2x5), 3 for 22x40 (-> 2x5 too). `flatten` picks how the
    conv output becomes [N, K]; only "flatten" works at every batch size in OpenCV 4.6."""

    def __init__(self, in_c=C, out=FEATURES, pools=2, flatten="flatten", two_outputs=False):
        super().__init__()
        self.flatten, self.two_outputs = flatten, two_outputs
        # ~ (x - mean) / std per channel, as tools/farod_train/model.py set_input_normalization
        mean = torch.tensor([110.0, 120.0, 130.0][:in_c])
        std = torch.tensor([60.0, 64.0, 70.0][:in_c])
        self.normalize = Affine((1 / std).view(-1, 1, 1), (-mean / std).view(-1, 1, 1))
        layers = [nn.Conv2d(in_c, 4, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2)]
        for _ in range(pools - 2):
            layers += [nn.Conv2d(4, 4, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2)]
        layers += [nn.Conv2d(4, 2, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2)]
        self.conv = nn.Sequential(*layers)
        self.k = 2 * 2 * 5
        self.fc = nn.Linear(self.k, out)
        self.standardize = Affine(torch.linspace(0.5, 3.0, out), torch.linspace(-0.2, 0.2, out))

    def forward(self, x):
        x = self.conv(self.normalize(x))
        if self.flatten == "flatten":
            f = torch.flatten(x, 1)
        elif self.flatten == "view_size":  # Shape/Gather/Concat/Reshape: evaluated once by OpenCV
            f = x.view(x.size(0), -1)
        elif self.flatten == "view_one":  # Reshape with the constant [1, -1]: batch 1 baked in
            f = x.view(1, -1)
        else:
            raise ValueError(self.flatten)
        y = self.standardize(torch.tanh(self.fc(f)))
        return (y, f) if self.two_outputs else y


class PooledNet(nn.Module):
    """Global average pool of the input, then linear 3 -> 240: the smallest net with the right
    declared shapes, for the wrong ones that need no convolution."""

    def __init__(self, bias_nan=False, scale_shape=(C, 1, 1)):
        super().__init__()
        self.normalize = Affine(torch.full(scale_shape, 1 / 255.0), torch.zeros(scale_shape))
        self.fc = nn.Linear(C, FEATURES)
        if bias_nan:
            with torch.no_grad():
                self.fc.bias[17] = float("nan")

    def forward(self, x):
        x = nn.functional.adaptive_avg_pool2d(self.normalize(x), 1)
        return self.fc(torch.flatten(x, 1))


class FullyConv(nn.Module):
    """1x1 conv to 240 channels and a global average pool, without flattening: [N, 240, 1, 1]."""

    def __init__(self):
        super().__init__()
        self.c = nn.Conv2d(C, FEATURES, 1)

    def forward(self, x):
        return nn.functional.adaptive_avg_pool2d(self.c(x / 255.0), 1)


def export(module, name, shape=(1, C, H, W), dynamic=True, dtype=torch.float32, dest=HERE, **kw):
    module.eval()
    module.to(dtype)
    path = os.path.join(dest, name)
    outs = kw.pop("output_names", ["features"])
    axes = {n: {0: "N"} for n in ["bgr"] + outs} if dynamic else None
    torch.onnx.export(module, torch.zeros(*shape, dtype=dtype), path, opset_version=OPSET,
                      input_names=["bgr"], output_names=outs, dynamic_axes=axes,
                      do_constant_folding=True, **kw)
    print(f"{name:36s} {os.path.getsize(path):7d} bytes")
    return path


def seeded(seed, cls, *args, **kw):
    torch.manual_seed(seed)
    return cls(*args, **kw)


def write_reference(path, windows, features):
    """The layout of tools/farod_train/export.py's reference.bin with classes = 0 (no head):
    char[8] "FARODREF"; uint32 version 1, n, 11, 20, 3, 240, 0; uint8 windows[n][11][20][3]
    (HWC BGR); float32 features[n][240]; uint8 labels[n] (all 255: no label). Little-endian."""
    n = len(windows)
    with open(path, "wb") as f:
        f.write(b"FARODREF" + struct.pack("<7I", 1, n, H, W, C, FEATURES, 0))
        f.write(np.ascontiguousarray(windows, np.uint8).tobytes())
        f.write(np.ascontiguousarray(features, "<f4").tobytes())
        f.write(np.full(n, 255, np.uint8).tobytes())
    print(f"{os.path.basename(path):36s} {os.path.getsize(path):7d} bytes")


def main():
    torch.set_num_threads(1)
    print("torch", torch.__version__, "opset", OPSET)
    good = seeded(1, TinyNet)
    export(good, "good.onnx")
    # Older exports list every initializer as a graph input too; only "bgr" is a real one.
    export(good, "good_initializers_as_inputs.onnx", keep_initializers_as_inputs=True)
    export(seeded(2, TinyNet, pools=3), "wrong_input_22x40.onnx", shape=(1, C, 22, 40))
    export(seeded(3, TinyNet, in_c=1), "wrong_channels_1.onnx", shape=(1, 1, H, W))
    export(seeded(4, TinyNet, out=128), "wrong_output_128.onnx")
    export(seeded(5, TinyNet, two_outputs=True), "two_outputs.onnx",
           output_names=["features", "flat"])
    export(seeded(6, FullyConv), "fully_conv_240x1x1.onnx")
    # Declares [N, 3, 11, 20] -> [N, 240], yet OpenCV 4.6 runs only the first batch size it sees.
    export(seeded(7, TinyNet, flatten="view_size"), "baked_batch_view_size.onnx")
    # Declares [1, 3, 11, 20] -> [1, 240] (static), and the Reshape's constant is [1, -1].
    export(seeded(8, TinyNet, flatten="view_one"), "baked_batch_reshape_1.onnx", dynamic=False)
    # Declares [N, 3, 11, 20] -> [N, 240]; its [1, 3, 1, 1] Mul constant fails at batch 2.
    export(seeded(12, PooledNet, scale_shape=(1, C, 1, 1)), "baked_batch_affine_1x3x1x1.onnx")
    export(seeded(9, PooledNet), "wrong_dtype_double.onnx", dtype=torch.float64)
    export(seeded(10, PooledNet, bias_nan=True), "nonfinite_output.onnx")

    rng = np.random.default_rng(11)
    windows = rng.integers(0, 256, size=(REF_WINDOWS, H, W, C), dtype=np.uint8)
    windows[0] = 0  # the extremes of the input range
    windows[1] = 255
    x = torch.from_numpy(windows).permute(0, 3, 1, 2).float().contiguous()  # raw 0..255, BGR
    with torch.no_grad():
        ref = good(x).numpy().astype(np.float32)
    write_reference(os.path.join(HERE, "good_reference.bin"), windows, ref)

    # Fuzz seeds: the smallest models (the fuzzer mutates better with short inputs), and one
    # that lists its initializers as inputs.
    os.makedirs(CORPUS, exist_ok=True)
    export(seeded(13, PooledNet), "pooled_initializers_as_inputs", dest=CORPUS,
           keep_initializers_as_inputs=True)
    for name in ["fully_conv_240x1x1.onnx", "wrong_dtype_double.onnx", "nonfinite_output.onnx"]:
        with open(os.path.join(HERE, name), "rb") as f:
            data = f.read()
        with open(os.path.join(CORPUS, name.replace(".onnx", "")), "wb") as f:
            f.write(data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
