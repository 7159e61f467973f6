"""Learned policies: ONNX models with metadata the runtime checks at load."""
