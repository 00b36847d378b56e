"""The model card's figures, written by the command that measures them (``glareguard model card``).

Every figure in ``metrics`` of a model's JSON (``drm_net.json``) comes from one run of this module:

- ``val_*`` / ``test_*``: ``evaluate_sequences`` (``glareguard model eval``) on the navigation-scene
  sequences of the validation and test splits of a corpus that ``glareguard.training.sim_corpus``
  regenerates from pinned seeds; ``val_tabletop_*`` / ``test_tabletop_*`` on its table-top sequences;
- ``real_*``: ``evaluate_real`` (``glareguard model eval-real``) on the real D435 frames.

``card_metrics`` is the pure part (results in, the metrics dict out); ``write_card_metrics`` replaces
the model JSON's ``metrics`` and records which command wrote them, so no figure is typed in by hand.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from glareguard.errors import ModelError
from glareguard.services.reliability.model_file import metadata_path, read_metadata, write_metadata
from glareguard.sim.tabletop import TABLETOP

# How the corpus is regenerated: the pinned generator of the shipped model's data (seeds in its docstring):
# 40 frames per recording, 4 seeds of the 9 navigation recordings, 4 table-top recordings per seed.
CORPUS_FRAMES = 40
CORPUS_SEEDS = 4
CORPUS_TABLETOP = 4
CORPUS_COMMAND = (
    f"python -m glareguard.training.sim_corpus CORPUS {CORPUS_FRAMES} {CORPUS_SEEDS} {CORPUS_TABLETOP}"
)


def split_by_scene(names: list[str], scene_of: dict[str, str]) -> tuple[list[str], list[str]]:
    """The navigation sequences and the table-top ones (``scene_of``: name -> info.yaml scene).

    The navigation figures are the ones the goal (sim test AUPRC >= 0.92) and earlier cards refer to;
    table-top sequences are scored apart so that adding them does not move that figure."""
    table = [n for n in names if scene_of.get(n) == TABLETOP]
    return [n for n in names if n not in table], table


def split_corpus_by_scene(corpus: Path, names: list[str]) -> tuple[list[str], list[str]]:
    """``split_by_scene`` with each recording's scene read from its ``info.yaml`` in ``corpus``."""
    from glareguard.recording import read_info

    return split_by_scene(names, {n: str(read_info(corpus / n).get("scene", "")) for n in names})


def card_metrics(
    val: dict[str, Any],
    test: dict[str, Any],
    real: dict[str, Any] | None,
    command: str,
    tabletop: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The ``metrics`` of a model JSON from ``evaluate_sequences`` (val, test: navigation sequences;
    ``tabletop``: the same per split for table-top sequences) and ``evaluate_real`` results;
    ``command`` is the command line that produced them (stored with them)."""
    out: dict[str, Any] = {}
    parts = [("val", val), ("test", test)]
    parts += [(f"{k}_tabletop", v) for k, v in (tabletop or {}).items()]
    for split, res in parts:
        for key in ("auprc", "f1_at_tau_r", "best_f1", "base_rate"):
            out[f"{split}_{key}"] = res[key]
        out[f"{split}_pixels"] = res["pixels"]
    out["definition_sim"] = val["definition"]
    if real is not None:
        o = real["overall"]
        out.update(
            {
                "real_dataset": real["dataset"],
                "real_auprc": o["auprc_model"],
                "real_auprc_heuristic": o["auprc_heuristic"],
                "real_auprc_oracle_mask": o.get("auprc_mask"),
                "real_base_rate": o["base_rate"],
                "real_ece": o["ece_model"],
                "real_ece_heuristic": o["ece_heuristic"],
                "real_counts": o["counts"],
                "definition_real": real["definitions"]["auprc"],
            }
        )
    out["written_by"] = command
    return out


def write_card_metrics(model_path: Path, metrics: dict[str, Any]) -> Path:
    """Replace ``metrics`` in the JSON beside ``model_path`` (every other key kept); returns its path."""
    meta = read_metadata(model_path)
    if meta is None:
        raise ModelError(
            f"{model_path} has no metadata file {metadata_path(model_path)} to write the card to"
        )
    meta.metrics = metrics
    return write_metadata(model_path, meta)
