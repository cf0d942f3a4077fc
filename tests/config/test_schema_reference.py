"""The schema: the public keys exist, and docs/scenario.md is the generated reference."""

from __future__ import annotations

from pathlib import Path

from afe_lab.config.schema import PUBLIC_KEYS, schema_field, schema_markdown

ROOT = Path(__file__).resolve().parents[2]

def test_public_keys_exist_and_are_documented():
    doc = schema_markdown()
    for key in PUBLIC_KEYS:
        schema_field(key)
        assert f"`{key}`" in doc
    reference = ROOT / "docs" / "scenario.md"
    assert reference.read_text() == doc, "docs/scenario.md is stale: run afe-lab schema --out"
