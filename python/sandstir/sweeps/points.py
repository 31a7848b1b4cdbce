"""The runs of a spec, resolved on the client: each run's scene and plan (no particles), the
hash of its resolved scene that names its run file (:func:`scene_hash`), and its accuracy
warnings or, for a parameter out of range, its error (:class:`_Point`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from sandstir import _core
from sandstir.exceptions import SandstirError, SceneError, SweepError
from sandstir.sweeps.spec import SweepSpec

#: Hex digits of the scene hash used in run file names (64 bits).
HASH_DIGITS = 16


def scene_hash(toml_text: str) -> str:
    """The run id: the first hex digits of SHA-256 of the resolved scene's TOML."""
    return hashlib.sha256(toml_text.encode()).hexdigest()[:HASH_DIGITS]


@dataclass


class _Point:
    index: int
    params: dict[str, Any]
    overrides: dict[str, Any]
    run_id: str
    error: str | None = None
    warnings: str = ""


def _resolve(spec: SweepSpec) -> list[_Point]:
    """Resolves every run's scene in this process: its hash names the file. A scene error (an
    unknown key, a wrong type) is the sweep's fault and raised; a parameter out of range is
    that run's failure."""
    points: list[_Point] = []
    for i, (params, over) in enumerate(spec.points()):
        try:
            # The scene and its plan only: no particles are built on the client.
            resolved = _core.resolve(spec.base, over)
        except SceneError as e:
            bad = [k for k in over if k.rsplit(".", 1)[-1] in str(e)]
            where = f" ({bad[0]} = {over[bad[0]]!r})" if bad else ""
            raise SweepError(f"run {i}{where}: {e}") from None
        except SandstirError as e:
            blob = json.dumps({"base": spec.base, "overrides": over}, sort_keys=True, default=str)
            rid = "invalid-" + hashlib.sha256(blob.encode()).hexdigest()[:HASH_DIGITS]
            points.append(_Point(i, params, over, rid, error=f"{type(e).__name__}: {e}"))
            continue
        msgs = "\n".join(f"{resolved.source}: {w}" for w in resolved.warnings)
        points.append(_Point(i, params, over, scene_hash(resolved.to_toml()), warnings=msgs))
    return points
