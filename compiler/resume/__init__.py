"""Resuming a stopped job: where it stopped, and what is left to paint."""
