"""The digest of the DP solver's source code, for the caches of DP results."""

from __future__ import annotations

from pathlib import Path

from exms_gym.digest import files_digest

__all__ = ["source_digest"]


def source_digest() -> str:
    """A digest of every module of ``dp_benchmark``: a changed solver gives another key."""
    return files_digest(Path(__file__).resolve().parent.rglob("*.py"))
