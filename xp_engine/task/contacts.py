"""Foot contact with the reference's one-step filter (``post_physics_step``).

contact = |F_foot| > threshold (2 N); contact_filt = contact OR the previous step's raw contact. The filter
covers PhysX's flickering contact reports; ``contact_filt`` feeds the proprio (49:53) and ``feet_edge``.
"""

from __future__ import annotations

import torch

__all__ = ["update_foot_contacts"]


def update_foot_contacts(
    feet_contact_forces_w: torch.Tensor, last_contact: torch.Tensor, threshold_n: float = 2.0
) -> torch.Tensor:
    """Filtered foot contact [N, 4] bool; stores this step's raw contact into ``last_contact`` in place.

    Args:
        feet_contact_forces_w: Net contact force per foot FR, FL, RR, RL [N], [N, 4, 3].
        last_contact: Raw contact of the previous step, [N, 4] bool; overwritten with this step's.
        threshold_n: ``TaskCfg.contact_threshold_n`` (2 N).
    """
    contact = torch.linalg.vector_norm(feet_contact_forces_w, dim=-1) > threshold_n
    filt = contact | last_contact
    last_contact.copy_(contact)
    return filt
