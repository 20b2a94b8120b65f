"""Reports: result files, tables (and, with the later methods, figures)."""
