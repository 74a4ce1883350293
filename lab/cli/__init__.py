"""The lab's commands, run through `ftc-controller calibrate` and `study` (controller.cli.lab)."""
