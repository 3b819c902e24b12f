"""flexirob's application layer: the CLI and the browser tool, wired onto flexirob_core."""
