"""A robot's rated payload (``rated_payload`` of a DH table, kg): what a value must be to be one.

Read by :func:`calibrate.kinematics.chain.dh_chain_from_text` as the file is loaded (so a rating of -3 kg is
refused whether or not a session declares a ``[payload]``) and by
:func:`calibrate.kinematics.gravity.rated_payload`, which limits a session's ``[payload]`` by it.
"""

from __future__ import annotations

from ..errors import ModelError

#: the largest rated payload a robot file may declare, kg: the heaviest serial arms made carry 2.3 t (FANUC
#: M-2000iA/2300); ten tonnes is a typing or unit error (g for kg)
RATED_PAYLOAD_BOUND = 1e4


def rated_payload_value(value, where: str) -> float:
    """A DH table's ``rated_payload`` (kg), refused unless a number in (0, :data:`RATED_PAYLOAD_BOUND`]: an arm
    rated for nothing (or less) carries no payload, and one heavier than any arm made is a unit mistake."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= RATED_PAYLOAD_BOUND:
        raise ModelError(f"{where}: expected the arm's rated payload in kg, a number in (0, {RATED_PAYLOAD_BOUND:g}] "
                         f"(the heaviest arms carry 2.3 t), found {value!r}"[:300])
    return float(value)
