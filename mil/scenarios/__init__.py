"""The built-in scenario library: the paper's Table 3 runs as plain format-v1 TOML files."""
