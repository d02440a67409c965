#!/usr/bin/env python3
"""Bad models for tests/vision.rs: an ONNX file whose input is not rover's
[N, 3, 64, 64] crops, and a file that is not ONNX at all. Needs `onnx`
(pip); the outputs are committed, so the suite does not.

    python3 scripts/vision_model_fixtures.py tests/fixtures/vision/models
"""
import pathlib
import sys

import onnx
from onnx import TensorProto, helper

out = pathlib.Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)

# A valid model that takes 32 x 32 crops: rover must refuse it by its shape.
x = helper.make_tensor_value_info("crops", TensorProto.FLOAT, ["N", 3, 32, 32])
y = helper.make_tensor_value_info("score", TensorProto.FLOAT, ["N"])
axes = helper.make_tensor("axes", TensorProto.INT64, [3], [1, 2, 3])
node = helper.make_node("ReduceMean", ["crops", "axes"], ["score"], keepdims=0)
graph = helper.make_graph([node], "wrong-input", [x], [y], initializer=[axes])
model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
model.ir_version = 8
onnx.checker.check_model(model)
onnx.save(model, out / "wrong-input.onnx")

# Not ONNX: the first bytes of a PNG, then garbage.
(out / "corrupt.onnx").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
for name in ("wrong-input", "corrupt"):
    (out / f"{name}.json").write_text('{"threshold": 0.5}\n')
print("wrote", *sorted(p.name for p in out.iterdir()))
