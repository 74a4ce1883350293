"""ftc-controller: the fault-tolerant formation controller (pure core + fixed-rate service)."""

from controller import native as _native

# Before any core module loads: the compiled core when its build is this source's
# (controller.native). `CORE.native` says which runs, `CORE.reason` why.
CORE = _native.select()
