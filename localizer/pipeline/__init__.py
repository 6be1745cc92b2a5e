"""Orchestration: the method registry, a run of many methods on one message stream, and
the offline run on a recorded dataset (an edge: it reads files and writes the report)."""
