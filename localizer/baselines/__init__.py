"""Baselines the paper's method is compared with, on identical inputs (seed section 3).

Every baseline follows ``localizer.protocol.Localizer`` and is driven by the same velocity
fusion (``localizer.core.motion.VelocityFusion``) as the CAN, so differences come from what
each does with u, the map and the sign fixes — not from a better or worse speed filter.
"""
