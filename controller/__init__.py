"""ftc-controller: the fault-tolerant formation controller (pure core + fixed-rate service)."""
