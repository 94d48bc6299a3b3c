"""A linear scene classifier shared by the laser and camera models: multinomial logistic regression.

Features are standardised and (optionally) extended by their squares, then ``softmax(W x + b)``
gives P(appearance class | features). Fitted by L-BFGS on the class-balanced cross-entropy with an
L2 penalty (scipy). The fitted model is a small JSON document (``mapping/data/laser_classifier.json``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.optimize import minimize

from mapping.errors import InputError

FloatArray = NDArray[np.float64]


def _softmax(z: FloatArray) -> FloatArray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


class LinearSceneClassifier(BaseModel):
    """``classes`` (C,), ``mean``/``scale`` (F,), ``weights`` (C, F') and ``bias`` (C,) with F' = F or 2F."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_: str = Field("semmap.scene-classifier/1", alias="schema")
    kind: Literal["laser", "camera"]
    classes: list[str]
    feature_names: list[str]
    expand: Literal["linear", "quadratic"] = "quadratic"
    mean: list[float]
    scale: list[float]
    weights: list[list[float]]
    bias: list[float]
    meta: dict[str, Any] = Field(default_factory=dict, description="training data, sensor setup, command")

    @model_validator(mode="after")
    def _shapes(self) -> LinearSceneClassifier:
        f = len(self.feature_names)
        if len(self.mean) != f or len(self.scale) != f:
            raise ValueError(f"mean: mean and scale need {f} values (one per feature)")
        width = f * (2 if self.expand == "quadratic" else 1)
        if len(self.weights) != len(self.classes) or any(len(w) != width for w in self.weights):
            raise ValueError(f"weights: need {len(self.classes)} rows of {width} values")
        if len(self.bias) != len(self.classes):
            raise ValueError(f"bias: need {len(self.classes)} values")
        return self

    def _design(self, x: FloatArray) -> FloatArray:
        z = (np.atleast_2d(x) - np.asarray(self.mean)) / np.asarray(self.scale)
        z = np.clip(z, -8.0, 8.0)  # far-out features (odd sensors) must not dominate the logit
        return np.hstack([z, z**2 - 1.0]) if self.expand == "quadratic" else z

    def predict_proba(self, features: FloatArray) -> FloatArray:
        """``(N, F)`` features → ``(N, C)`` class probabilities."""
        w, b = np.asarray(self.weights), np.asarray(self.bias)
        return _softmax(self._design(features) @ w.T + b)

    def predict(self, features: FloatArray) -> list[str]:
        return [self.classes[i] for i in self.predict_proba(features).argmax(axis=1)]

    def probs_dict(self, features: FloatArray) -> dict[str, float]:
        """One feature vector → class → probability (the form of an ``appearance`` event)."""
        return {c: float(p) for c, p in zip(self.classes, self.predict_proba(features)[0])}

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.write_text(json.dumps(self.model_dump(by_alias=True), separators=(",", ":")) + "\n")
        return p


def load_classifier(path: str | Path) -> LinearSceneClassifier:
    p = Path(path)
    try:
        return LinearSceneClassifier.model_validate_json(p.read_text())
    except OSError as exc:
        raise InputError(p, 0, "", f"cannot read: {exc}") from None
    except ValueError as exc:
        raise InputError(p, 0, "", f"not a scene classifier: {exc}") from None


def fit_linear_classifier(
    features: FloatArray,
    labels: list[str],
    *,
    kind: Literal["laser", "camera"],
    classes: list[str],
    feature_names: list[str],
    l2: float = 1e-3,
    expand: Literal["linear", "quadratic"] = "quadratic",
    meta: dict[str, Any] | None = None,
) -> LinearSceneClassifier:
    """Class-balanced multinomial logistic regression (L-BFGS); ``features`` ``(N, F)``."""
    x = np.asarray(features, dtype=float)
    y = np.array([classes.index(c) for c in labels])
    mean = x.mean(axis=0)
    scale = np.where(x.std(axis=0) > 1e-9, x.std(axis=0), 1.0)
    probe = LinearSceneClassifier(
        kind=kind, classes=classes, feature_names=feature_names, expand=expand, mean=mean.tolist(),
        scale=scale.tolist(), weights=[[0.0] * (x.shape[1] * (2 if expand == "quadratic" else 1))] * len(classes),
        bias=[0.0] * len(classes),
    )
    z = probe._design(x)
    n, f = z.shape
    c = len(classes)
    onehot = np.eye(c)[y]
    counts = np.bincount(y, minlength=c).astype(float)
    sample_w = (n / (c * np.maximum(counts, 1.0)))[y] / n

    def loss(theta: FloatArray) -> tuple[float, FloatArray]:
        w, b = theta[: c * f].reshape(c, f), theta[c * f:]
        p = _softmax(z @ w.T + b)
        ll = -float(np.sum(sample_w * np.log(np.maximum(p[np.arange(n), y], 1e-300))))
        g = (p - onehot) * sample_w[:, None]
        gw = g.T @ z + l2 * w
        return ll + 0.5 * l2 * float(np.sum(w * w)), np.concatenate([gw.ravel(), g.sum(axis=0)])

    res = minimize(loss, np.zeros(c * f + c), jac=True, method="L-BFGS-B", options={"maxiter": 2000})
    w, b = res.x[: c * f].reshape(c, f), res.x[c * f:]
    return probe.model_copy(update={"weights": w.tolist(), "bias": b.tolist(), "meta": dict(meta or {})})


def confusion_matrix(truth: list[str], predicted: list[str], classes: list[str]) -> FloatArray:
    """``(C, C)`` counts, rows = true class, columns = predicted class."""
    m = np.zeros((len(classes), len(classes)))
    for t, p in zip(truth, predicted):
        m[classes.index(t), classes.index(p)] += 1
    return m
