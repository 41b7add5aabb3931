"""Procedural residential block."""
