"""Gesture recognition at run time: features, the ONNX model and its contract, sliding
windows over a stream, and post-processing filters. Never imports torch."""
