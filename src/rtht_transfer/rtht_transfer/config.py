"""Parameters of the ``transfer`` node (pure, no rclpy).

Only the loop rate for now: the pass-through has nothing to tune, and there is
no ``compensator`` switch until there is more than one compensator.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.params import ParamSpec, rate_spec
from rtht_transfer.compensator import TransferSystem

PARAMETERS: tuple[ParamSpec, ...] = (rate_spec(),)


def build_core(values: Mapping[str, Any]) -> TransferSystem:
    """The transfer system of a resolved parameter set."""
    return TransferSystem()
