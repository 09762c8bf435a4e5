"""Process-wide torch settings for training and inference on this CPU."""

from __future__ import annotations

import ctypes
import ctypes.util

import torch

from tia_drake.config import ConfigError

DEVICES = ("cpu", "cuda", "auto")


def resolve_device(name: str) -> torch.device:
    """'cpu', 'cuda' or 'auto' (cuda where torch sees a GPU, else cpu) as a torch device; one error otherwise."""
    if name not in DEVICES:
        raise ConfigError(f"device {name!r}: expected one of {', '.join(DEVICES)}")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda': torch sees no CUDA GPU here (this torch is "
                                f"{torch.__version__}); use --device cpu or auto")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(name)


def configure_torch(threads: int) -> None:
    """``torch.set_num_threads(threads)`` and glibc heap reuse (below); call before building models."""
    _reuse_freed_memory()
    torch.set_num_threads(threads)


def _reuse_freed_memory() -> None:
    """Keep freed activation buffers in the heap instead of returning them to the kernel.

    glibc hands allocations above its mmap threshold (at most 32 MB) straight back to the kernel
    when freed, so every training step would page-fault its large activations in again. No effect,
    and no error, where the C library is not glibc.
    """

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(-3, 1 << 30)  # M_MMAP_THRESHOLD: 1 GiB
        libc.mallopt(-1, (1 << 31) - 1)  # M_TRIM_THRESHOLD: never trim the top of the heap
    except (OSError, AttributeError):
        pass
