"""Scenarios, the in-process closed-loop simulator, bringup, recording, analysis and studies."""
