"""Developer tools that are not part of the installed programs (demo, docs generation)."""
