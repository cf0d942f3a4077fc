"""Package data: the shipped lessons, one folder each (lesson.toml + lesson.md)."""
