"""`make demo`: the paper's Figure 2 scenario, live, on two processes over Zenoh."""
