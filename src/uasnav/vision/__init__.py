"""Landmark recognition by image matching: features, matching, recognition, arrival, relocalisation."""
