"""What both programs share around their work: the Zenoh flags, the exit codes and the one
mapping from error to exit code, the request/reply helper of the client commands, the shape of a
`run` command (signals, logging, the session's close), the choice of a compiled build at
import (`ftccli.native`), and how late a loop's sleeps may end (`ftccli.timerslack`).

Imported by `plant.cli` and `controller.cli`, `ftccli.native` by `plant` and `controller`
themselves and `ftccli.timerslack` by both programs' real-time loops (neither imports typer).
`protocol`, the package a robot driver needs, does not import it. This package knows nothing
of what the commands do.
"""
