"""ftc-plant: a pymunk simulator of differential-drive robots that speaks the ftc protocol."""

from plant import native as _native

# Before any per-step module loads: the compiled ones when their build is this source's
# (plant.native). `BUILD.native` says which runs, `BUILD.reason` why.
BUILD = _native.select()
