"""The one optimiser of both networks: Adam (Section IV-C), in its multi-tensor form.

`foreach=True` updates all parameters with a few fused multi-tensor ops instead of a loop
over tensors: the same arithmetic in the same order, so the weights are bit-identical to the
per-tensor loop (torch's CPU default) and only faster (docs/method.md, "Where a paper-size run's
time goes").
`fused=True` would be faster still, but it rounds differently and would change every hash.
"""

from collections.abc import Iterable

import torch


def adam(
    params: Iterable[torch.nn.Parameter], lr: float, weight_decay: float = 0.0
) -> torch.optim.Adam:
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, foreach=True)
