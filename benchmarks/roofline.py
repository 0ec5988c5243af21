"""The SSD training step against its own floor on this core: FLOPs, bytes and the best conv rates.

One step (forward, the Eq. 1-2 loss, backward, Adam) is counted twice: its FLOPs with torch's
FlopCounterMode (only the convolutions have any; the rest is elementwise and memory-bound) and
the bytes every aten op reads and writes (a dispatch mode summing the tensors each op takes
and returns, views excepted: what an unfused eager step moves). The floor is then

    floor = sum over the step's conv layers of oneDNN's best time for that conv
            (forward + the backward the step asks for), timed alone on the same shapes
          + the other ops' bytes / this core's copy bandwidth at the step's tensor sizes,

in each precision (bf16 is the autocast of the forward pass, so its convs run in bf16 and
move bf16 tensors). `share = floor / step`: the step timed in the same loop as the conv
microbenchmarks, best of the rounds for each, so a shared core's load falls on both alike.
Times are the thread's CPU time (torch runs one thread here): on cores shared with other
work the wall clock also counts the time slices the others get; `step_ms_wall_median` is the
wall clock's figure beside it. `fused_heads_speedup`: the same step with the heads' convs
run apart, timed in the same rounds (median of the pairs' ratios).
"""

import time

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten
from torch.utils.flop_counter import FlopCounterMode

from siamgrasp.models.ssd import GraspSample, SSDConfig, SSDTrainer, build_ssd, network
from siamgrasp.models.ssd.network import count_parameters
from siamgrasp.models.ssd.training import prepare_samples

_CONV_OPS = ("aten.convolution.default", "aten.convolution_backward.default")
DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16}


def random_samples(cfg: SSDConfig, n: int, side: int = 300) -> list[GraspSample]:
    """Random camera-1 images with one grasp box each (what the bare step trains on)."""
    rng = np.random.default_rng(0)
    return [
        GraspSample(
            rng.integers(0, 255, (side, side, 3), dtype=np.uint8),
            np.array([side / 2, side / 2, 40.0, 12.0, 0.3]),
            0.5,
            5,
        )
        for _ in range(n)
    ]


def trainer_and_batch(cfg: SSDConfig) -> tuple[SSDTrainer, tuple]:
    trainer = SSDTrainer(build_ssd(cfg, seed=0), cfg, seed=0)
    samples = random_samples(cfg, cfg.train.batch_size)
    return trainer, trainer.draw_batch(prepare_samples(samples, cfg.arch.input_size))


class _ByteCounter(TorchDispatchMode):
    """Bytes each aten op reads (tensor arguments) and writes (tensor results), by op kind."""

    def __init__(self) -> None:
        super().__init__()
        self.conv = 0
        self.other = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        if torch.Tag.view_copy in func.tags or func.is_view or "empty" in str(func):
            return out
        tensors = [t for t in tree_flatten((args, kwargs, out))[0] if isinstance(t, torch.Tensor)]
        moved = sum(t.numel() * t.element_size() for t in tensors)
        if str(func) in _CONV_OPS:
            self.conv += moved
        else:
            self.other += moved
        return out


def step_counts(cfg: SSDConfig) -> dict:
    """FLOPs (forward / backward convs) and bytes (convs / the rest) of one training step."""
    trainer, batch = trainer_and_batch(cfg)
    trainer.step(batch)  # Adam's state exists from here, as in every later step
    with FlopCounterMode(display=False) as flops:
        trainer.step(batch)
    bytes_moved = _ByteCounter()
    with bytes_moved:
        trainer.step(batch)
    by_op = {str(op): n for op, n in flops.get_flop_counts()["Global"].items()}
    return {
        "parameters": count_parameters(trainer.model),
        "gflop": round(flops.get_total_flops() / 1e9, 3),
        "gflop_forward": round(by_op.get("aten.convolution", 0) / 1e9, 3),
        "gflop_backward": round(by_op.get("aten.convolution_backward", 0) / 1e9, 3),
        "mb_conv_ops": round(bytes_moved.conv / 1e6, 1),
        "mb_other_ops": round(bytes_moved.other / 1e6, 1),
    }


class ConvLayer:
    """One conv of the step, on its batch's shape, timed alone (channels_last, oneDNN)."""

    def __init__(self, conv: torch.nn.Conv2d, input_shape: tuple, dtype: torch.dtype) -> None:
        layout = torch.channels_last
        self.x = torch.rand(input_shape, dtype=dtype).contiguous(memory_format=layout)
        self.w = conv.weight.detach().to(dtype).contiguous(memory_format=layout)
        self.b = None if conv.bias is None else conv.bias.detach().to(dtype)
        self.args = (conv.stride, conv.padding, conv.dilation, False, (0, 0), conv.groups)
        y = self.forward()
        self.grad = torch.rand_like(y)
        # The image needs no gradient: the first conv's backward is its weights' alone.
        self.mask = [input_shape[1] != 3, True, self.b is not None]
        self.flops = 2 * y.numel() * self.w[0].numel() * (1 + sum(self.mask[:2]))

    def forward(self) -> torch.Tensor:
        return torch.ops.aten.convolution(self.x, self.w, self.b, *self.args)

    def backward(self) -> tuple:
        bias = None if self.b is None else [self.b.shape[0]]
        return torch.ops.aten.convolution_backward(
            self.grad, self.x, self.w, bias, *self.args, self.mask
        )

    def seconds(self) -> float:
        """One forward and one backward, timed once (callers keep the best of rounds)."""
        started = time.thread_time()
        self.forward()
        self.backward()
        return time.thread_time() - started


def conv_layers(model: torch.nn.Module, cfg: SSDConfig, dtype: torch.dtype) -> list[ConvLayer]:
    """Every conv of the detector with the input shape it sees at the training batch size."""
    seen: list[tuple[torch.nn.Conv2d, tuple]] = []
    hooks = [
        m.register_forward_hook(lambda mod, inp, _out: seen.append((mod, tuple(inp[0].shape))))
        for m in model.modules()
        if isinstance(m, torch.nn.Conv2d)
    ]
    side = cfg.arch.input_size
    with torch.no_grad():
        model(torch.rand(cfg.train.batch_size, 3, side, side))
    for hook in hooks:
        hook.remove()
    return [ConvLayer(conv, shape, dtype) for conv, shape in seen]


def copy_bandwidth(megabytes: float, repeats: int = 30) -> float:
    """Best bytes/s of one copy (read + write) of a tensor of this size."""
    src = torch.rand(int(megabytes * 1e6 / 4))
    dst = torch.empty_like(src)
    best = float("inf")
    for _ in range(repeats):
        started = time.thread_time()
        dst.copy_(src)
        best = min(best, time.thread_time() - started)
    return 2 * src.numel() * 4 / best


def gemm_rate(dtype: torch.dtype, n: int = 1024, repeats: int = 10) -> float:
    """Best FLOP/s of an n^3 matrix multiply: the core's own ceiling, beside the convs'."""
    a, b = torch.rand(n, n).to(dtype), torch.rand(n, n).to(dtype)
    best = float("inf")
    for _ in range(repeats + 2):
        started = time.thread_time()
        a @ b
        best = min(best, time.thread_time() - started)
    return 2 * n**3 / best


def roofline(cfg: SSDConfig, precision: str, rounds: int = 12) -> dict:
    """The step in `precision` against its floor: rounds alternate one step and one pass
    over the conv microbenchmarks; each keeps its best round."""
    cfg = cfg.replace(train_precision=precision)
    counts = step_counts(cfg)
    trainer, batch = trainer_and_batch(cfg)
    layers = conv_layers(trainer.model, cfg, DTYPES[precision])
    separate, _ = trainer_and_batch(cfg)  # the same step with the heads' convs apart
    for _ in range(3):  # oneDNN's primitives and Adam's state built
        trainer.step(batch)
        _separate_heads_step(separate, batch)
        [layer.seconds() for layer in layers]
    step_best, conv_best = float("inf"), [float("inf")] * len(layers)
    steps, walls, apart = [], [], []
    for _ in range(rounds):
        started, wall = time.thread_time(), time.perf_counter()
        trainer.step(batch)
        steps.append(time.thread_time() - started)
        walls.append(time.perf_counter() - wall)
        step_best = min(step_best, steps[-1])
        apart.append(_separate_heads_step(separate, batch))
        conv_best = [min(b, layer.seconds()) for b, layer in zip(conv_best, layers, strict=True)]
    largest = max(layer.x.numel() * layer.x.element_size() for layer in layers) / 1e6
    bandwidth = copy_bandwidth(largest)
    conv_s = sum(conv_best)
    other_s = counts["mb_other_ops"] * 1e6 / bandwidth
    floor = conv_s + other_s
    rates = [layer.flops / t for layer, t in zip(layers, conv_best, strict=True)]
    return counts | {
        "precision": precision,
        "step_ms_best": round(1000 * step_best, 1),
        "step_ms_median": round(1000 * float(np.median(steps)), 1),
        "step_ms_wall_median": round(1000 * float(np.median(walls)), 1),
        "conv_floor_ms": round(1000 * conv_s, 1),
        "conv_gflop_per_s_best_layer": round(max(rates) / 1e9, 1),
        "conv_gflop_per_s_all_layers": round(
            sum(layer.flops for layer in layers) / conv_s / 1e9, 1
        ),
        "copy_gb_per_s": round(bandwidth / 1e9, 1),
        "copy_size_mb": round(largest, 1),
        "other_floor_ms": round(1000 * other_s, 1),
        "floor_ms": round(1000 * floor, 1),
        "share_of_floor": round(floor / step_best, 3),
        "compute_floor_ms_at_best_layer_rate": round(1000 * counts["gflop"] * 1e9 / max(rates), 1),
        "gemm_1024_gflop_per_s": round(gemm_rate(DTYPES[precision]) / 1e9, 1),
        "step_ms_best_separate_heads": round(1000 * min(apart), 1),
        "fused_heads_speedup": round(float(np.median(np.array(apart) / np.array(steps))), 3),
    }


def _separate_heads_step(trainer: SSDTrainer, batch: tuple) -> float:
    """CPU seconds of one step with the heads' four convs run apart (network.py's own
    switch), the way every step ran before the fused path: its figure beside the step's."""
    fused = network._FUSED_HEADS_BACKBONES
    network._FUSED_HEADS_BACKBONES = ()
    try:
        started = time.thread_time()
        trainer.step(batch)
        return time.thread_time() - started
    finally:
        network._FUSED_HEADS_BACKBONES = fused


def roofline_record(cfg: SSDConfig, rounds: int = 12) -> dict:
    """Both precisions, fp32 first; the shapes and the settings they were measured at."""
    by_precision = {p: roofline(cfg, p, rounds) for p in DTYPES}
    return {
        "settings": {
            "backbone": cfg.arch.backbone,
            "input_size": cfg.arch.input_size,
            "batch_size": cfg.train.batch_size,
            "torch_threads": torch.get_num_threads(),
            "rounds": rounds,
        },
        **by_precision,
    }
