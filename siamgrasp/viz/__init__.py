"""Rerun recordings of trial histories, figures and reports (issue 7 fills this subpackage)."""
