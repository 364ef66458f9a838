"""Fitting: the problem, least squares, sampling, checkpoints, the pipeline, batches,
calibration."""
