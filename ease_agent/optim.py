"""The optimiser every learner here builds: Adam (or AdamW) with torch's fused CPU kernel.

The fused kernel updates all parameters in one pass instead of a dozen tensor operations per
parameter group; on the predictor's 0.9 M parameters it took 1.7 ms a step against 5.9 ms for
torch's default (foreach) Adam and 8.2 ms for the per-tensor loop on one thread here
(benchmarks/README.md, "Perception step"). Same algorithm, so results differ only by rounding.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


def adam(parameters: Iterable[torch.nn.Parameter], learning_rate: float, *,
         weight_decay: float = 0.0, decoupled: bool = False) -> torch.optim.Optimizer:
    """Adam (AdamW when `decoupled`), fused."""
    kind = torch.optim.AdamW if decoupled else torch.optim.Adam
    return kind(parameters, lr=learning_rate, weight_decay=weight_decay, fused=True)


def load_optimiser_state(optimiser: torch.optim.Optimizer, state: dict) -> None:  # type: ignore[type-arg]
    """Load a saved state but keep the optimiser's kernel: torch's `load_state_dict` takes every
    group option from the file, so a state saved before the fused kernel would switch it off."""
    kernel = [(group.get("fused"), group.get("foreach")) for group in optimiser.param_groups]
    optimiser.load_state_dict(state)
    for group, (fused, foreach) in zip(optimiser.param_groups, kernel, strict=True):
        group["fused"], group["foreach"] = fused, foreach
        if fused:  # the fused kernel keeps `step` beside the parameter, as a float32 tensor
            for parameter in group["params"]:
                held = optimiser.state.get(parameter, {})
                if isinstance(held.get("step"), torch.Tensor):
                    held["step"] = held["step"].to(device=parameter.device, dtype=torch.float32)
