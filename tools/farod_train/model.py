"""The FAR-OD feature CNN (Hadsell et al. sec. 5.2: "a trained convolutional neural network ...
The output of the network is a 240 dimension feature vector") and its training head.

Exported graph (what the firmware runs), input raw BGR floats 0..255, [N, 3, 11, 20]:
  x * in_scale + in_shift           per channel: (x - mean) / std of the training windows
  conv3x3 3->16, maxpool 2, ReLU    -> 16 x 5 x 10
  conv3x3 16->32, maxpool 2, ReLU   -> 32 x 2 x 5
  conv3x3 32->64, ReLU              -> 64 x 2 x 5
  conv2x5 64->240 (a fully connected layer over the 64 x 2 x 5 map), flatten, tanh
  t * feat_scale + feat_shift       per feature: zero mean, unit variance on training windows
The head, linear 240->3 with softmax, is the firmware's online classifier in form
(p = softmax(W [x; 1])); it is trained here and exported as that classifier's defaults.

No BatchNorm and no dropout: both make a 2-process DistributedDataParallel run compute something
else than one process does (per-rank batch statistics and buffers; per-rank random masks), and
the 2-process result is tested to match the single-process one.
"""
import torch
import torch.nn as nn

IN_C, IN_H, IN_W = 3, 11, 20
FEATURES = 240
CLASSES = 3


class Affine(nn.Module):
    """y = x * scale + shift with fixed (non-trained) per-channel constants. Exports as ONNX
    Mul + Add with constant tensors, which OpenCV 4.6's dnn imports as a Scale layer."""

    def __init__(self, shape):
        super().__init__()
        self.register_buffer("scale", torch.ones(shape))
        self.register_buffer("shift", torch.zeros(shape))

    def forward(self, x):
        return x * self.scale + self.shift


class FeatureNet(nn.Module):
    """[N, 3, 11, 20] raw BGR 0..255 -> [N, 240] features. The only part that is exported."""

    def __init__(self):
        super().__init__()
        self.normalize = Affine((IN_C, 1, 1))
        # Pool before ReLU: the same function (both are monotonic), ReLU on a quarter of the
        # values.
        self.conv = nn.Sequential(
            nn.Conv2d(IN_C, 16, 3, padding=1), nn.MaxPool2d(2), nn.ReLU(),  # 11x20 -> 5x10
            nn.Conv2d(16, 32, 3, padding=1), nn.MaxPool2d(2), nn.ReLU(),  # 5x10 -> 2x5
            nn.Conv2d(32, 64, 3, padding=1), nn.ReLU(),
        )
        # The fully connected layer as a convolution covering the whole map: the same
        # arithmetic, but run by oneDNN instead of Debian torch's reference BLAS (BLAS_INFO=
        # generic), which made a Linear 640->240 2.4x slower to train on one core.
        self.fc = nn.Conv2d(64, FEATURES, (2, 5))
        # tanh rather than ReLU: a ReLU unit that dies in training is a feature that is 0 for
        # every window, useless to the online classifier; tanh features stay informative.
        self.standardize = Affine((FEATURES,))

    def forward(self, x):
        x = self.fc(self.conv(self.normalize(x)))
        # torch.flatten exports as ONNX Flatten; x.view(x.size(0), -1) exports a Shape/Reshape
        # chain that OpenCV 4.6 evaluates once and then rejects every batch size but the first.
        x = torch.tanh(torch.flatten(x, 1))
        return self.standardize(x)


class Trainer(nn.Module):
    """Features + the linear head, for training with cross-entropy."""

    def __init__(self):
        super().__init__()
        self.features = FeatureNet()
        self.head = nn.Linear(FEATURES, CLASSES)

    def forward(self, x):
        return self.head(self.features(x))


def set_input_normalization(net, mean_bgr, std_bgr):
    net.normalize.scale.copy_(torch.as_tensor(1.0 / std_bgr, dtype=torch.float32).view(-1, 1, 1))
    net.normalize.shift.copy_(
        torch.as_tensor(-mean_bgr / std_bgr, dtype=torch.float32).view(-1, 1, 1))


@torch.no_grad()
def standardize_features(model, windows_u8, floor=1e-2, batch=1024):
    """Sets FeatureNet.standardize so the features have zero mean and unit variance on
    `windows_u8` (a sample of the training windows), and rewrites the head so that its logits
    are unchanged: W t + b = (W diag(sd)) f + (W mu + b) for f = (t - mu) / sd.

    Unit variance because the firmware's online classifier takes its learning rate for features
    of that scale (nav/farod/online_classifier.hpp). The floor keeps a near-constant feature from
    being amplified into noise. Returns (mu, sd) as numpy arrays."""
    net = model.features
    net.standardize.scale.fill_(1.0)
    net.standardize.shift.fill_(0.0)
    chunks = [net(to_input(windows_u8[i:i + batch])).double()
              for i in range(0, len(windows_u8), batch)]
    t = torch.cat(chunks)
    mu, sd = t.mean(0), t.std(0, unbiased=False).clamp_min(floor)
    net.standardize.scale.copy_((1.0 / sd).float())
    net.standardize.shift.copy_((-mu / sd).float())
    w, b = model.head.weight.double(), model.head.bias.double()
    model.head.bias.copy_((b + w @ mu).float())
    model.head.weight.copy_((w * sd).float())
    return mu.numpy(), sd.numpy()


def to_input(windows_u8):
    """uint8 [B, 11, 20, 3] HWC BGR -> float [B, 3, 11, 20] raw 0..255, as the firmware feeds
    (cv::dnn::blobFromImages with scale 1, no mean, swapRB false)."""
    return torch.from_numpy(windows_u8).permute(0, 3, 1, 2).float().contiguous()


def n_params(m):
    return sum(p.numel() for p in m.parameters())
