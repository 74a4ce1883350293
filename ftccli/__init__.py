"""What the command lines of both programs share: the Zenoh flags, the exit codes and the one
mapping from error to exit code, the request/reply helper of the client commands, and the shape
of a `run` command (signals, logging, the session's close).

Imported by `plant.cli` and `controller.cli` only. `protocol`, the package a robot driver needs,
does not import it (nor typer). This package knows nothing of what the commands do.
"""
