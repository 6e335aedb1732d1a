"""Generates wrong_shape.onnx for the ForecastError::ShapeMismatch test:
a valid ONNX model with input x [batch, 72, 5] and output y [batch, 72, 5]
(an Identity), i.e. loadable but with the wrong output shape. Committed, so
the Rust tests need no Python; re-run with the tools/forecast venv to
regenerate:  python make_wrong_shape.py"""
import onnx
from onnx import TensorProto, helper

x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", 72, 5])
y = helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", 72, 5])
g = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "wrong_shape", [x], [y])
m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
m.ir_version = 8
onnx.checker.check_model(m)
onnx.save(m, "wrong_shape.onnx")
