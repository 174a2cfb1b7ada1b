"""Single process or torchrun: who am I, and the few collectives the trainer needs.

Started by torchrun (RANK and WORLD_SIZE in the environment) the trainer joins the process group
with env:// rendezvous: gloo on CPU, nccl with --device cuda. Otherwise it is rank 0 of 1 and
no process group exists; the collectives below are then identities, so the training loop has
one code path for both.
"""
import os
import sys

import torch
import torch.distributed as dist


class Context:
    def __init__(self, device="cpu"):
        self.distributed = "RANK" in os.environ and "WORLD_SIZE" in os.environ
        self.rank = int(os.environ.get("RANK", 0))
        self.world = int(os.environ.get("WORLD_SIZE", 1))
        self.local_rank = int(os.environ.get("LOCAL_RANK", 0))
        if device == "cuda":
            if not torch.cuda.is_available():
                raise RuntimeError("--device cuda: this torch has no usable CUDA device")
            self.device = torch.device("cuda", self.local_rank)
            torch.cuda.set_device(self.device)
        else:
            self.device = torch.device("cpu")
        self.backend = "nccl" if device == "cuda" else "gloo"
        if self.distributed:
            if not dist.is_available() or (self.backend == "gloo" and not dist.is_gloo_available()):
                raise RuntimeError(f"torch.distributed with {self.backend} is not available")
            dist.init_process_group(backend=self.backend, init_method="env://")

    @property
    def is_main(self):
        return self.rank == 0

    def log(self, msg):
        """A line on stderr; from rank 0 only, so a 2-process run does not print everything
        twice (the other ranks report through their return code and torchrun's logs)."""
        if self.is_main:
            print(msg, file=sys.stderr, flush=True)

    def sum(self, values):
        """Element-wise sum over ranks of a list of floats, in float64 (every rank gets it)."""
        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        if self.distributed:
            dist.all_reduce(t, op=dist.ReduceOp.SUM)
        return t.cpu().tolist()

    def barrier(self):
        if self.distributed:
            dist.barrier()

    def close(self):
        if self.distributed and dist.is_initialized():
            dist.destroy_process_group()
