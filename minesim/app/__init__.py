"""The application layer: the ``minesim`` command line and the online runner.

The only place in ``minesim`` that imports ``localizer`` (``tests/test_architecture.py``):
the simulator ends at sensor data, ground truth and the prior map; this layer feeds them to
the localizer online, or runs it on a recording.
"""
