"""Marvelmind ingestion: validation, filtering, pose estimate; simulated hedgehogs; serial driver."""
