"""The dock command line and its tools: demo, recording, replay, reports."""
