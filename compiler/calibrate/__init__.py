"""Calibration from photos: a photographed sheet or painting brought onto the canvas frame."""
