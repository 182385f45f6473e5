"""The trained gesture model at run time: onnxruntime, and the contract in its metadata.

The ONNX file carries one metadata entry, ``wisp_hmi``, JSON with: ``format`` and
``version``, ``labels`` (output order; ``rest`` is the null class), ``features`` (the
FeatureSpec: channels and units by name, rate, length, derived channels),
``normalization`` (per feature channel mean and std, already applied inside the graph),
``window_s`` and ``hop_s`` for streams, ``thresholds`` (recommended per label),
``training`` (a summary) and ``versions``. The runtime checks it and refuses a mismatch.
"""

from __future__ import annotations

import json
import os

import numpy as np

from hmi.recognition.features import FeatureSpec, RecognitionError

FORMAT = "wisp-hmi gesture model"
VERSION = 1
REQUIRED = ("format", "version", "labels", "features", "window_s", "hop_s", "thresholds")


class GestureModel:
    """A loaded model: ``predict`` maps (n, C, L) features to (n, K) probabilities."""

    def __init__(self, path: str, threads: int = 1):
        import onnxruntime as ort

        if not os.path.isfile(path):
            raise RecognitionError(f"no model file at {path}: train one with `hmi train` or "
                                   "use the bundled models/default.onnx")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self._session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise RecognitionError(f"{path} is not a readable ONNX model ({type(exc).__name__}): "
                                   "train it again") from None
        meta = self._session.get_modelmeta().custom_metadata_map.get("wisp_hmi")
        if meta is None:
            raise RecognitionError(f"{path} has no wisp-hmi contract in its metadata: it was not "
                                   "made by `hmi train`; train it again")
        try:
            self.contract = json.loads(meta)
        except ValueError:
            self.contract = None
        if not isinstance(self.contract, dict):
            raise RecognitionError(f"{path}: its wisp-hmi contract is not a JSON object: the file "
                                   "is damaged; train it again")
        missing = [k for k in REQUIRED if k not in self.contract]
        if self.contract.get("format") != FORMAT or missing:
            raise RecognitionError(f"{path}: its metadata is not a wisp-hmi model contract "
                                   f"(missing {', '.join(missing) or 'format'})")
        if self.contract["version"] != VERSION:
            raise RecognitionError(f"{path} is model format {self.contract['version']}; this "
                                   f"wisp-hmi reads {VERSION}: upgrade, or train again")
        self.path = path
        try:
            self._read_contract(self.contract)
        except (TypeError, ValueError, KeyError, AttributeError) as exc:
            raise RecognitionError(f"{path}: its wisp-hmi contract is malformed ({type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else 'a wrong value'}): "
                                   "train it again") from None
        inp = self._session.get_inputs()[0]
        self._input = inp.name
        shape = inp.shape
        expected = (len(self.spec.feature_names), self.spec.length)
        if len(shape) != 3 or tuple(shape[1:]) != expected:
            raise RecognitionError(f"{path}: the network takes {shape[1:]}, its contract says "
                                   f"{expected}: the file is inconsistent; train it again")
        out = self._session.get_outputs()[0].shape
        if out[-1] != len(self.labels):
            raise RecognitionError(f"{path}: {out[-1]} outputs for {len(self.labels)} labels")

    def _read_contract(self, c: dict) -> None:
        labels = c["labels"]
        if not (isinstance(labels, list) and labels and all(isinstance(x, str) and x for x in labels)
                and len(set(labels)) == len(labels) and "rest" in labels):
            raise ValueError("labels must be distinct names, rest among them")
        self.labels: list[str] = list(labels)
        self.spec = FeatureSpec.from_dict(c["features"])
        self.window_s = float(c["window_s"])
        self.hop_s = float(c["hop_s"])
        if not (np.isfinite(self.window_s) and np.isfinite(self.hop_s) and 0 < self.hop_s <= self.window_s):
            raise ValueError("window_s and hop_s must be positive, hop_s at most window_s")
        self.thresholds: dict[str, float] = {str(k): float(v) for k, v in dict(c["thresholds"]).items()}

    def predict(self, features: np.ndarray) -> np.ndarray:
        """(n, C, L) float32 -> (n, K) class probabilities."""
        x = np.ascontiguousarray(features, dtype=np.float32)
        if x.ndim != 3 or x.shape[1:] != (len(self.spec.feature_names), self.spec.length):
            raise RecognitionError(f"features of shape {x.shape[1:]} do not fit the model "
                                   f"({len(self.spec.feature_names)}, {self.spec.length})")
        return self._session.run(None, {self._input: x})[0]
