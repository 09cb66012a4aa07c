"""The proxies: attachment points (level 1), collision volumes (level 2), the skeleton (level 3)."""
