"""The *correction* of M+C (thesis 3.3) and the policy file every correction policy shares.

A correction policy pi_corr: Z -> A is built from a demonstration database. Unlike a model it
may answer ``None``, "no opinion": no demonstration close enough, an empty bin, a partition
nobody demonstrated. ``None`` and a zero correction are different facts; callers keep them
apart (a zero correction *was* applied, ``None`` means the model ran alone).

Policy file (``.npz``, written by :func:`save_policy`, read by :func:`load_policy`):

- ``meta``: UTF-8 JSON as a uint8 array::

      {"format": "mrmc.correction_policy", "version": 1,
       "kind": "<key of POLICY_KINDS>", "class": "module:Class",
       "state_names": [...], "action_names": [...],
       "params": {... JSON parameters of the kind ...},
       "provenance": {... who/what/when made it: sessions, selection, method, counts ...},
       "saved_utc": "2026-...Z"}

- ``arr.<name>``: the kind's numeric arrays (fitted tables, demonstration points).

The class is chosen from the explicit table :data:`POLICY_KINDS` (lazy ``"module:Class"``
strings) by ``kind``; a domain with its own kinds passes a table that extends it.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from robot_side.common.lazy import resolve
from robot_side.recording.npz_record import NpzRecordError, read_npz_record

POLICY_FORMAT = "mrmc.correction_policy"
POLICY_VERSION = 1

# kind -> "module:Class". Imported only when a file of that kind is loaded.
POLICY_KINDS: dict[str, str] = {
    "normal_fit_per_bin": "robot_side.mc.generalisers:NormalFitPerBin",
    "locally_weighted_regression": "robot_side.mc.generalisers:LocallyWeightedRegression",
    "most_similar_state": "robot_side.mc.generalisers:MostSimilarState",
    "linear_coupling": "robot_side.mc.generalisers:LinearCoupling",
}

_ARRAY_PREFIX = "arr."


class PolicyFileError(ValueError):
    """A policy file that cannot be used; the message names the file and what is wrong."""


@runtime_checkable
class CorrectionPolicy(Protocol):
    """pi_corr: a state (in this policy's ``state_names`` order) -> a correction or no opinion.

    Attributes:
        kind: the key of :data:`POLICY_KINDS` that loads this class.
        state_names: names of the state components the policy reads, in order. The domain
            builds the state vector from them (e.g. the walk's ``"phase"``,
            ``"AccelerometerX_counts"``).
        action_names: names of the correction components it answers, in order (e.g. the
            walk's joint-space ``C_roll_left, ...`` or task-space ``C_x_left, ...``).
    """

    kind: str
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]

    def correction(self, state: np.ndarray) -> np.ndarray | None:
        """The correction (len(action_names),) for ``state`` (len(state_names),), or None."""
        ...

    def to_params(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON-able parameters, named numeric arrays) that ``from_params`` rebuilds it from."""
        ...

    @classmethod
    def from_params(
        cls, params: dict[str, Any], arrays: dict[str, np.ndarray], *,
        state_names: tuple[str, ...], action_names: tuple[str, ...],
    ) -> CorrectionPolicy:
        """Rebuild a policy saved by ``to_params``; raise ValueError naming what is wrong."""
        ...


def _class_path(obj: object) -> str:
    return f"{type(obj).__module__}:{type(obj).__qualname__}"


def save_policy(policy: CorrectionPolicy, path: str | Path, provenance: Mapping[str, Any]) -> Path:
    """Write ``policy`` with its ``provenance`` to ``path`` (atomically: temp file + rename).

    Args:
        policy: any ``CorrectionPolicy`` whose ``kind`` is a key of :data:`POLICY_KINDS`
            (or of the table its loader will be given).
        path: the file to write (conventionally ``*.policy.npz``; ``.npz`` is what numpy writes).
        provenance: JSON-able record of how the policy was made, e.g. ``{"sessions": [...],
            "selection": {...}, "method": "lwr", "n_points": 25428, "fit_s": 0.2}``.
    """
    path = Path(path)
    params, arrays = policy.to_params()
    meta = {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "kind": policy.kind,
        "class": _class_path(policy),
        "state_names": list(policy.state_names),
        "action_names": list(policy.action_names),
        "params": params,
        "provenance": dict(provenance),
        "saved_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
    }
    try:
        meta_bytes = json.dumps(meta).encode()
    except TypeError as exc:
        raise PolicyFileError(f"{path}: provenance/params are not JSON-able ({exc})") from exc
    payload = {f"{_ARRAY_PREFIX}{k}": np.asarray(v) for k, v in arrays.items()}
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        np.savez(fh, meta=np.frombuffer(meta_bytes, dtype=np.uint8), **payload)
    os.replace(tmp, path)
    return path


def read_policy_meta(path: str | Path) -> dict[str, Any]:
    """The ``meta`` record of a policy file (kind, names, params, provenance) without building it."""
    meta, _ = _read(Path(path))
    return meta


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        meta, stored = read_npz_record(path)
    except NpzRecordError as exc:
        raise PolicyFileError(f"{path}: not a policy file: {exc}") from exc
    arrays = {k[len(_ARRAY_PREFIX):]: v for k, v in stored.items() if k.startswith(_ARRAY_PREFIX)}
    if meta.get("format") != POLICY_FORMAT:
        raise PolicyFileError(f"{path}: not a policy file: its format is {meta.get('format')!r}, "
                              f"not {POLICY_FORMAT!r}")
    if meta.get("version") != POLICY_VERSION:
        raise PolicyFileError(
            f"{path}: version {meta.get('version')!r} is not {POLICY_VERSION} (this mrmc reads only {POLICY_VERSION})"
        )
    return meta, arrays


def _import_class(spec: str) -> type:
    return resolve(spec, what="policy kind")


def load_policy(path: str | Path, *, kinds: Mapping[str, str] = POLICY_KINDS) -> CorrectionPolicy:
    """Load a policy file written by :func:`save_policy`.

    The provenance is available afterwards as ``policy.provenance`` (a dict) when the class
    allows the attribute, and always through :func:`read_policy_meta`.

    Raises:
        PolicyFileError: the file is missing, not a policy file, of another format version,
            of a kind not in ``kinds``, or its contents do not build a policy.
    """
    path = Path(path)
    meta, arrays = _read(path)
    kind = meta.get("kind")
    if kind not in kinds:
        raise PolicyFileError(f"{path}: kind {kind!r} is not one of {sorted(kinds)}")
    cls = _import_class(kinds[kind])
    try:
        policy = cls.from_params(
            dict(meta.get("params", {})), arrays,
            state_names=tuple(meta.get("state_names", ())), action_names=tuple(meta.get("action_names", ())),
        )
    except (KeyError, ValueError, TypeError) as exc:
        raise PolicyFileError(f"{path}: {kind} policy does not load ({type(exc).__name__}: {exc})") from exc
    try:
        policy.provenance = dict(meta.get("provenance", {}))  # type: ignore[attr-defined]
    except AttributeError:
        pass
    return policy
