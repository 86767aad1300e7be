"""The encoder through ONNX Runtime: the same network, exported from torch, run by ORT's CPU
kernels. Measured 1.8x faster than torch for EfficientNet-B0 `features[:8]` on one thread here
(benchmarks/README.md), and equal within 1e-4 of the feature scale (tested).

The session is built from the torch module as it is at the first frame (after a checkpoint has
loaded its weights); whoever changes the module's weights afterwards asks for a new one.
"""

from __future__ import annotations

import io

import numpy as np
import torch


class EncoderBackendError(RuntimeError):
    """A backend that cannot run here; the message says what to use instead."""


class OnnxEncoder:
    def __init__(self, net: torch.nn.Module, input_size: int, threads: int | None,
                 outputs: tuple[str, ...] = ("features",)) -> None:
        try:
            import onnxruntime
        except ImportError:
            raise EncoderBackendError("the onnxruntime backend needs the onnxruntime package; "
                                      "install it or use the torch backend") from None
        example = torch.zeros(1, 3, input_size, input_size)
        buffer = io.BytesIO()
        # The TorchScript exporter: one static graph, a dynamic batch axis for recalibration-size
        # batches; the module is frozen (eval, no grad) so batch norm folds into the convolutions.
        # `outputs` names what the module's forward returns, in order (one map, or two stages).
        dynamic_axes = {name: {0: "batch"} for name in ("image", *outputs)}
        torch.onnx.export(net.eval(), (example,), buffer, input_names=["image"], output_names=list(outputs),
                          dynamic_axes=dynamic_axes, opset_version=17, dynamo=False)
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
        # ORT's worker threads spin while idle by default, taking the cores from whatever shares
        # them (the learner, the twin's renderer): they sleep instead.
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = onnxruntime.InferenceSession(buffer.getvalue(), options,
                                                    providers=["CPUExecutionProvider"])

    def __call__(self, batch: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Every output, in the order named at construction."""
        images = np.ascontiguousarray(batch.numpy())  # ORT takes plain NCHW, not channels-last strides
        return tuple(torch.from_numpy(output) for output in self.session.run(None, {"image": images}))
