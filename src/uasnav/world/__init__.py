"""Worlds: satellite mosaics with georeference, the procedural residential block, landmark grids."""
