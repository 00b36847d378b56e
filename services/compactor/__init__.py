"""The compactor service: compact costmaps for links between hosts."""
