"""Scenario settings and the TOML loader: ``settings`` (each setting once), ``scenario`` (the
validated scenario), ``loader`` (files, merging, validation)."""
