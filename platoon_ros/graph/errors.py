"""The error of the run engine: a run that could not be set up, start or complete."""


class GraphError(Exception):
    """
    A run the engine refused or that did not complete; the message says why.

    An input it refuses (naming the option or field and what was expected), a graph that did not
    connect, a node that failed (with its log), a foreign node on the run's domain, a run that did
    not end in time, a record that is not whole. ``platoon`` prints it as one line and exits with
    status 2 (platoon_ros.cli.main).
    """
