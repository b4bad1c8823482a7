"""What every router of the web app works with, passed to each explicitly."""

from __future__ import annotations

from dataclasses import dataclass

from .jobs import Runner
from .limits import Limits
from .security import Tokens
from .store import Store


@dataclass(frozen=True)
class WebState:
    """The app's database, solver processes, limits and access tokens (None: open)."""

    store: Store
    runner: Runner
    limits: Limits
    tokens: Tokens | None
