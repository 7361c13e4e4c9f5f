"""Files: scenario files and their schema, result folders, campaigns."""
