"""Seeing the fleet: a live Foxglove view of the wire (`ftc-controller view`) and MCAP files made
from recordings (`ftc-controller export`), with the same channels.

`frame` and `documents` are pure (no Foxglove, no Zenoh, no clock); `channels` is the one module
that imports `foxglove` (the optional `viz` extra), and only the two commands import it, so
`ftc-controller run` and `status` never load it. Nothing here imports `plant` or pymunk: the view
is an observer of the wire contract, like any other client.
"""
