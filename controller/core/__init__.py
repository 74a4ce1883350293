"""The pure core of the controller: no I/O, no clock, no randomness.

Modules in this package must not import zenoh, msgpack, typer, time, threading or random
(tests/controller/test_core_purity.py enforces it). Everything they need arrives as arguments.
Import from the modules themselves (docs/CONTROLLER.md lists them): this package re-exports
nothing, so that a command line that needs only the gain calculator does not load numpy.
"""
