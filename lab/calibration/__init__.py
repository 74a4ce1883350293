"""Calibration of the settling-time model y(x) = a·e^(−b·x) + c on a plant, and the paper's studies.

`experiment` runs one lockstep trial (plant physics and controller core, no Zenoh, no clock),
`fit` fits (a, b, c) by nonlinear least squares, `sweep` spreads trials over processes and
builds the coefficient table, `studies` are the paper's Table 5 and the compensation comparison,
`plots` draws them (matplotlib, optional). None of this is imported by the controller core.
"""
