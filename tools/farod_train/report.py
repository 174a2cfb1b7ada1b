"""Progress on stderr and the training-curve figure.

The progress line is plain text: on a terminal it is redrawn in place with a carriage return;
into a pipe or a log file (torchrun --tee, CI) it is a new line at most every `every` seconds
and at each epoch's end, so a log never fills with hundreds of redraws.
"""
import sys
import time


def _hms(s):
    s = int(max(0, s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    def __init__(self, epochs, batches, enabled=True, stream=None, every=10.0):
        self.epochs, self.batches, self.enabled = epochs, batches, enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every = every
        self.t0 = time.perf_counter()
        self.last = -1e9
        self.done_batches, self.windows = 0, 0

    def update(self, epoch, batch, loss, windows):
        """After batch `batch` (1-based) of epoch `epoch` (1-based); `windows` in this batch
        summed over all ranks. The ETA assumes the remaining epochs run to the end (early
        stopping can only make it shorter)."""
        self.done_batches += 1
        self.windows += windows
        if not self.enabled:
            return
        now = time.perf_counter()
        end = batch == self.batches
        if not (end or now - self.last >= (0.25 if self.tty else self.every)):
            return
        self.last = now
        elapsed = now - self.t0
        rate = self.windows / elapsed if elapsed > 0 else 0.0
        left = self.epochs * self.batches - self.done_batches
        eta = left * elapsed / self.done_batches
        line = (f"epoch {epoch}/{self.epochs} batch {batch}/{self.batches} loss {loss:.4f} "
                f"{rate:.0f} win/s ETA {_hms(eta)}")
        if self.tty:
            self.stream.write("\r" + line.ljust(79) + ("\n" if end else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def rate(self):
        elapsed = time.perf_counter() - self.t0
        return self.windows / elapsed if elapsed > 0 else 0.0


def write_curve_png(curve, best_epoch, path, title):
    """Train loss, validation loss (left axis) and validation error rates in % (right axis)
    against the epoch, in the manner of Hadsell et al.'s Fig. 8. matplotlib (python3-matplotlib)
    if installed, else a plainer figure drawn with PIL (python3-pil); returns the backend used,
    or None when neither is installed (the JSON curve is then the only record)."""
    ep = [r["epoch"] for r in curve]
    series = [("train loss", [r["train_loss"] for r in curve], "tab:blue", 0),
              ("validation loss", [r["val_loss"] for r in curve], "tab:orange", 0),
              ("validation error %", [100 * r["val_error"] for r in curve], "tab:red", 1),
              ("val. balanced error %", [100 * r["val_balanced_error"] for r in curve],
               "tab:purple", 1)]
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        plt = None
    if plt is not None:
        fig, ax = plt.subplots(figsize=(7, 4.2), dpi=100)
        ax2 = ax.twinx()
        for name, ys, color, right in series:
            (ax2 if right else ax).plot(ep, ys, marker="o", ms=3, color=color, label=name,
                                        ls="--" if right else "-")
        ax.axvline(best_epoch, color="grey", lw=0.8, ls=":", label="exported (best) epoch")
        ax.set_xlabel("epoch")
        ax.set_ylabel("cross-entropy loss (class-weighted)")
        ax2.set_ylabel("validation error rate (%)")
        ax2.set_ylim(bottom=0)
        ax.set_ylim(bottom=0)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper right")
        fig.tight_layout()
        fig.savefig(path + ".tmp.png")
        plt.close(fig)
        backend = "matplotlib"
    else:
        try:
            from PIL import Image, ImageDraw
        except ImportError:
            return None
        _pil_plot(Image, ImageDraw, ep, series, path + ".tmp.png", title)
        backend = "pil"
    import os
    os.replace(path + ".tmp.png", path)
    return backend


def _pil_plot(Image, ImageDraw, ep, series, path, title):
    W, H, L, R, T, B = 700, 420, 70, 70, 30, 50
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    colors = {"tab:blue": (31, 119, 180), "tab:orange": (255, 127, 14), "tab:red": (214, 39, 40),
              "tab:purple": (148, 103, 189)}
    d.rectangle([L, T, W - R, H - B], outline="black")
    x0, x1 = min(ep), max(max(ep), min(ep) + 1)
    top = [max(max(s[1]) for s in series if s[3] == k) * 1.05 or 1.0 for k in (0, 1)]

    def px(e, y, right):
        return (L + (e - x0) / (x1 - x0) * (W - L - R), H - B - y / top[right] * (H - T - B))

    for k in range(5):
        fy = H - B - k / 4 * (H - T - B)
        d.text((5, fy - 5), f"{top[0] * k / 4:.3g}", fill="black")
        d.text((W - R + 5, fy - 5), f"{top[1] * k / 4:.3g}", fill="black")
    for e in ep:
        d.text((px(e, 0, 0)[0] - 3, H - B + 5), str(e), fill="black")
    d.text((W // 2 - 20, H - 20), "epoch", fill="black")
    d.text((5, T - 20), "loss (left)  /  validation error % (right)", fill="black")
    d.text((L + 5, 5), title[:90], fill="black")
    for i, (name, ys, color, right) in enumerate(series):
        pts = [px(e, y, right) for e, y in zip(ep, ys)]
        if len(pts) > 1:
            d.line(pts, fill=colors[color], width=2)
        d.text((L + 10, T + 8 + 14 * i), name, fill=colors[color])
    img.save(path, format="PNG")
