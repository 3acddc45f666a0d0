"""Figures and tables rebuilt from run results: arrive with issue #6."""
