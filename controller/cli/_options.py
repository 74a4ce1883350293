"""Options several controller commands share, declared once so their words agree."""

from __future__ import annotations

from typing import Annotated

import typer

from controller.core.laws import Law

TableOption = Annotated[
    str | None,
    typer.Option(
        "--table",
        metavar="FILE|paper",
        help="Coefficient table TOML, or paper (the paper's Table 4). Default: the table "
        "shipped for the law, calibrated on the built-in plant.",
    ),
]
LawOption = Annotated[
    Law,
    typer.Option(
        "--law", help="Control law: tracking (feedforward, pursuit) or the paper's point law."
    ),
]
