"""Shipped pretrained weights (see MODEL_CARD.md and manifest.json)."""
